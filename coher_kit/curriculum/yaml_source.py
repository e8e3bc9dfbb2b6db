"""Read a YAML file into plain Python data plus a map from YAML paths to line numbers.

PyYAML composes the node graph (aliases are shared nodes, so composing is linear); we build the
data ourselves, counting every node we expand, so an alias bomb ("billion laughs") is refused
after MAX_NODES instead of eating memory. Files above MAX_BYTES are refused before parsing.
"""

from __future__ import annotations

import dataclasses
import os

import yaml

MAX_BYTES = 1 << 20
MAX_NODES = 100_000

ERR_NOT_FOUND = "no such file"
ERR_IS_DIR = "is a directory, not a curriculum file"
ERR_TOO_BIG = "file is {size} bytes; curriculum files are limited to {limit} bytes"
ERR_BINARY = "not a UTF-8 text file (binary data at byte {pos})"
ERR_EMPTY = "file is empty; a curriculum is a YAML mapping"
ERR_TOO_MANY_NODES = f"document expands to more than {MAX_NODES} YAML nodes (alias bomb?); refused"
ERR_TOO_DEEP = "YAML nesting is too deep"
ERR_KEY_TYPE = "mapping keys must be plain strings"
ERR_DUP_KEY = "duplicate key '{key}' (first at line {first})"


class SourceError(Exception):
    """The file cannot be read as YAML; carries a 1-based line and column."""

    def __init__(self, message: str, line: int = 1, column: int = 1):
        super().__init__(message)
        self.message, self.line, self.column = message, line, column


@dataclasses.dataclass
class YamlSource:
    data: object
    lines: dict[tuple, tuple[int, int]]  # path -> (line, column) of the value, 1-based
    key_lines: dict[tuple, tuple[int, int]]  # path -> (line, column) of the mapping key
    text: str

    def line_of(self, loc: tuple, key: bool = False) -> tuple[int, int]:
        """Line of the deepest known prefix of loc (a missing key points at its parent)."""
        loc = tuple(loc)
        if key and loc in self.key_lines:
            return self.key_lines[loc]
        while loc and loc not in self.lines:
            loc = loc[:-1]
        return self.lines.get(loc, (1, 1))


def _mark(node) -> tuple[int, int]:
    return node.start_mark.line + 1, node.start_mark.column + 1


class _Builder:
    def __init__(self) -> None:
        self.count = 0
        self.lines: dict[tuple, tuple[int, int]] = {}
        self.key_lines: dict[tuple, tuple[int, int]] = {}
        self.constructor = yaml.SafeLoader("")  # only its scalar constructors are used

    def build(self, node, path: tuple):
        self.count += 1
        if self.count > MAX_NODES:
            raise SourceError(ERR_TOO_MANY_NODES, *_mark(node))
        self.lines.setdefault(path, _mark(node))
        if isinstance(node, yaml.MappingNode):
            own = sum(k.tag != "tag:yaml.org,2002:merge" for k, _ in node.value)
            try:
                self.constructor.flatten_mapping(node)  # `<<` merges: merged pairs first, then own
            except yaml.MarkedYAMLError as e:  # e.g. `<<:` followed by a scalar
                mark = e.problem_mark or e.context_mark
                line, col = (mark.line + 1, mark.column + 1) if mark else _mark(node)
                raise SourceError(f"YAML merge error: {e.problem or e.context or 'bad << merge'}", line, col) from None
            n_merged = len(node.value) - own
            pairs: dict[str, tuple] = {}
            first: dict[str, int] = {}
            for n, (knode, vnode) in enumerate(node.value):
                if not isinstance(knode, yaml.ScalarNode) or knode.tag != "tag:yaml.org,2002:str":
                    raise SourceError(ERR_KEY_TYPE, *_mark(knode))
                key = knode.value
                if n < n_merged:  # YAML merge: the first merged mapping wins, own keys override
                    pairs.setdefault(key, (knode, vnode))
                    continue
                if key in first:
                    raise SourceError(ERR_DUP_KEY.format(key=key, first=first[key]), *_mark(knode))
                first[key] = _mark(knode)[0]
                pairs[key] = (knode, vnode)
            out: dict[str, object] = {}
            for key, (knode, vnode) in pairs.items():
                self.key_lines[path + (key,)] = _mark(knode)
                out[key] = self.build(vnode, path + (key,))
            return out
        if isinstance(node, yaml.SequenceNode):
            return [self.build(item, path + (i,)) for i, item in enumerate(node.value)]
        try:
            return self.constructor.construct_object(node, deep=True)
        except yaml.YAMLError as e:
            raise SourceError(f"cannot read value: {getattr(e, 'problem', None) or e}", *_mark(node)) from None


def read_yaml(path: str | os.PathLike) -> YamlSource:
    """Read and parse one YAML file; raises SourceError with a line for every failure."""
    try:
        size = os.path.getsize(path)
        if os.path.isdir(path):
            raise SourceError(ERR_IS_DIR)
        if size > MAX_BYTES:
            raise SourceError(ERR_TOO_BIG.format(size=size, limit=MAX_BYTES))
        with open(path, "rb") as f:
            raw = f.read(MAX_BYTES + 1)
    except FileNotFoundError:
        raise SourceError(ERR_NOT_FOUND) from None
    except IsADirectoryError:
        raise SourceError(ERR_IS_DIR) from None
    except OSError as e:
        raise SourceError(f"cannot read file: {e.strerror or e}") from None
    return parse_yaml_bytes(raw)


def parse_yaml_bytes(raw: bytes) -> YamlSource:
    if len(raw) > MAX_BYTES:
        raise SourceError(ERR_TOO_BIG.format(size=len(raw), limit=MAX_BYTES))
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise SourceError(ERR_BINARY.format(pos=nul), raw[:nul].count(b"\n") + 1)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SourceError(ERR_BINARY.format(pos=e.start), raw[: e.start].count(b"\n") + 1) from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        msg = " ".join(str(x) for x in (e.context, e.problem) if x) or "YAML syntax error"
        raise SourceError(f"YAML syntax error: {msg}", mark.line + 1 if mark else 1, mark.column + 1 if mark else 1) from None
    except yaml.YAMLError as e:
        raise SourceError(f"YAML error: {e}") from None
    except RecursionError:
        raise SourceError(ERR_TOO_DEEP) from None
    if node is None:
        raise SourceError(ERR_EMPTY)
    builder = _Builder()
    try:
        data = builder.build(node, ())
    except RecursionError:
        raise SourceError(ERR_TOO_DEEP) from None
    return YamlSource(data=data, lines=builder.lines, key_lines=builder.key_lines, text=text)
