"""Browser preview of a curriculum's stages (viser), static HTML pages and MuJoCo thumbnails.

`convert` turns a compiled MuJoCo model into viser-ready primitives (pure, unit-tested);
`server` is the thin viser layer over it; `commands` adds `coher-kit preview`.
"""
