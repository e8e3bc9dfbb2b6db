"""Goal-selection plug-ins of the one trainer: HGG (Ren et al. 2019) and CHER (Fang et al. 2019)."""
