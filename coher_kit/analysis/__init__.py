"""Reading and reshaping training runs after the fact: forking a run at a checkpoint with changed
settings (`coher-kit fork`), episodes per stage (`coher-kit analyze stages`) and what a push run's
training episodes did to the cube (`coher-kit analyze contacts`). Nothing here trains."""


class AnalysisError(ValueError):
    """Bad input to an analysis: the message names the file or option and what is wrong. exit_code
    2 for a bad option value, 1 for a file that cannot be used."""

    def __init__(self, message: str, exit_code: int = 1):
        super().__init__(message)
        self.exit_code = exit_code
