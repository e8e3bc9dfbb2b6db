"""Printable measurement sheet of a layout (SVG and PDF, one A3 landscape page, matplotlib).

* Top view in the Franka base frame, seen from above with the robot at the bottom (+x up the page,
  +y to the left): table, obstacles, cube and goal regions, gripper start, robot base and its x axis.
  Every obstacle centre is dimensioned from the table's near edge (the robot side), from the table's
  right edge and from the robot base axis (the base x axis).
* Two elevations along the table axes (front: looking away from the robot; side: from the robot's
  right) with every obstacle's height above the table top: for pick-and-place stage 3 'tall_wall'
  (the last) these are the walls of the paper's Fig. 5 (0.5 m, 0.3 m, 0.9 m).
* A table of the numbers, including the faces' distances from the table edges, which is what a tape
  measure gives.
Text stays text in the SVG (searchable, and the tests read the numbers back).
"""

from __future__ import annotations

import io
import os
import textwrap
from pathlib import Path

import numpy as np

from coher_kit.franka._io import write_atomic
from coher_kit.franka.layout import BASE_FRAME, LayoutDoc, LayoutItem, box_corners

A3_LANDSCAPE_IN = (16.54, 11.69)
DIM_COLOUR = "#004488"
FONT = 7


def _page(p_base) -> np.ndarray:
    """Base-frame (x, y) -> top-view page (u, v): +y to the left, +x up."""
    p = np.asarray(p_base, dtype=float)
    return np.stack([-p[..., 1], p[..., 0]], axis=-1)


def _fmt(x: float) -> str:
    return f"{x + 0.0:.3f}"


class _Frames:
    """Table-frame geometry of a layout (table edges are the physical references)."""

    def __init__(self, doc: LayoutDoc):
        self.mount = doc.table_mounting()
        t = doc.item("table")
        self.half = np.asarray(t.size_m[:2]) / 2.0  # table half width (x) and half depth (y)

    def to_table(self, p_base) -> np.ndarray:
        return self.mount.point_to_table(p_base)

    def to_base(self, p_table) -> np.ndarray:
        return self.mount.point_to_base(p_table)

    def table_aabb(self, it: LayoutItem) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners of an item's box in the table frame."""
        c = self.to_table(box_corners(np.asarray(it.center_m), np.asarray(it.size_m), it.yaw_deg))
        return c.min(axis=0), c.max(axis=0)


def _dim(ax, a, b, text: str, colour: str = DIM_COLOUR):
    """A dimension line with arrows between page points a and b and its label; returns the label."""
    ax.annotate("", xy=b, xytext=a, arrowprops=dict(arrowstyle="<->", color=colour, lw=0.7, shrinkA=0, shrinkB=0))
    mid = (np.asarray(a) + np.asarray(b)) / 2.0
    return ax.text(*mid, text, fontsize=FONT, color=colour, ha="center", va="center",
                   bbox=dict(boxstyle="square,pad=0.1", fc="white", ec="none", alpha=0.85))  # fmt: skip


def declutter(ax, labels, fixed=(), step_pt: float = FONT * 1.4, tries: int = 40) -> None:
    """Move labels (matplotlib Text in data coordinates, in order) down the page one text line at
    a time until none overlaps an earlier one or a `fixed` text: dimension labels of neighbouring
    obstacles would print over each other."""
    fig = ax.figure
    ax.apply_aspect()  # the final data-to-page mapping, as the saved page has it
    renderer = fig.canvas.get_renderer()
    placed = [t.get_window_extent(renderer).expanded(1.05, 1.15) for t in fixed]
    for t in labels:
        for _ in range(tries):
            box = t.get_window_extent(renderer).expanded(1.05, 1.15)
            if not any(box.overlaps(b) for b in placed):
                break
            x, y = ax.transData.transform(t.get_position())
            t.set_position(ax.transData.inverted().transform((x, y - step_pt * fig.dpi / 72.0)))
        placed.append(t.get_window_extent(renderer).expanded(1.05, 1.15))


def _poly(ax, corners_page, **kw) -> None:
    from matplotlib.patches import Polygon

    ax.add_patch(Polygon(corners_page, closed=True, **kw))


def _top_view(ax, doc: LayoutDoc, fr: _Frames) -> None:
    obstacles = doc.of_kind("obstacle")
    table = doc.item("table")
    _poly(ax, _page(box_corners(np.asarray(table.center_m), np.asarray(table.size_m), table.yaw_deg)[4:, :2]),
          fc="#e8dcc8", ec="black", lw=1.2)  # fmt: skip
    styles = {"object_region": ("#f5c400", "cube region"), "goal_region": ("#1a66ff", "goal region")}
    for kind, (colour, label) in styles.items():
        for it in doc.of_kind(kind):
            foot = box_corners(np.asarray(it.center_m), np.asarray(it.size_m), it.yaw_deg)[:4, :2]
            _poly(ax, _page(foot), fc=colour, alpha=0.18, ec=colour, ls="--", lw=1.0)
            # Label near the region's robot-side edge: the centre is where the gripper start often is.
            at = np.asarray(it.center_m[:2]) - (0.4 * it.size_m[0], 0.0)
            ax.text(*_page(at), label, fontsize=FONT, color=colour, ha="center", va="center")
    for it in obstacles:
        foot = box_corners(np.asarray(it.center_m), np.asarray(it.size_m), it.yaw_deg)[:4, :2]
        _poly(ax, _page(foot), fc=tuple(it.rgba or (1, 0, 1, 1))[:3], alpha=0.8, ec="black", lw=0.8)
    for it in doc.of_kind("gripper_start"):
        ax.plot(*_page(it.center_m[:2]), marker="x", color="black", ms=6)
        ax.text(*(_page(it.center_m[:2]) + (0.0, 0.015)), "gripper start", fontsize=FONT, ha="center")
    # Robot base: the origin of panda_link0 and its x axis (the reference line for y offsets).
    from matplotlib.patches import Circle

    ax.add_patch(Circle((0, 0), 0.07, fc="#cccccc", ec="black", lw=1.0))
    ax.annotate("", xy=(0, 0.15), xytext=(0, 0), arrowprops=dict(arrowstyle="->", color="red", lw=1.5))
    ax.annotate("", xy=(-0.15, 0), xytext=(0, 0), arrowprops=dict(arrowstyle="->", color="green", lw=1.5))
    ax.text(0.01, 0.15, "x", color="red", fontsize=FONT + 2)
    ax.text(-0.15, 0.01, "y", color="green", fontsize=FONT + 2)
    ax.text(0.08, -0.05, f"Franka base ({BASE_FRAME})", fontsize=FONT)
    far = max(0.9, max(it.max_corner_m[0] for it in doc.items) + 0.1)
    ax.plot([0, 0], [0, far], color="black", lw=0.6, ls="-.")
    ax.text(0.005, far, "robot base axis (x)", fontsize=FONT, rotation=90, va="top")
    # Dimensions of every obstacle centre, staggered, each label naming its obstacle and reference.
    hx, hy = fr.half
    labels = []
    for i, it in enumerate(obstacles):
        ct = fr.to_table(it.center_m)
        near = fr.to_base((-hx, ct[1], 0.0))[:2]
        right = fr.to_base((ct[0], -hy, 0.0))[:2]
        c = np.asarray(it.center_m[:2])
        ax.text(*(_page(c) + (0.0, 0.012)), it.name, fontsize=FONT, ha="center", weight="bold")
        # Staggered beside the centre (along the table's -y), with a thin extension line to it.
        side = fr.to_base((ct[0], ct[1] - 0.015 - 0.02 * i, 0.0))[:2] - c
        ax.plot(*np.stack([_page(c), _page(c + side)]).T, color=DIM_COLOUR, lw=0.4)
        labels.append(_dim(ax, _page(near + side), _page(c + side), f"{it.name}: {_fmt(ct[0] + hx)} from near edge"))
        labels.append(_dim(ax, _page(right), _page(c), f"{it.name}: {_fmt(ct[1] + hy)} from right edge"))
        axis_pt = np.array([c[0] + 0.03 * (i + 1), 0.0])
        labels.append(_dim(ax, _page(axis_pt), _page((axis_pt[0], c[1])), f"{it.name}: {_fmt(c[1])} from base axis",
                           colour="#aa3377"))
    # Table edges named, so that the dimensions read "from the near edge" / "from the right edge".
    ax.text(*_page(fr.to_base((-hx, 0, 0))[:2] + (-0.02, 0)), "table near edge (robot side)",
            fontsize=FONT, ha="center", va="top")  # fmt: skip
    ax.text(*_page(fr.to_base((0, -hy, 0))[:2] + (0, -0.02)), "table right edge", fontsize=FONT,
            rotation=90, ha="left", va="center")  # fmt: skip
    ax.set_aspect("equal")
    ax.autoscale_view()
    declutter(ax, labels)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_xlabel("-y in the base frame, m (robot's left is on the left)", fontsize=FONT + 1)
    ax.set_ylabel("x in the base frame, m", fontsize=FONT + 1)
    ax.tick_params(labelsize=FONT)
    ax.set_title("Top view: blue dimensions from the table edges, purple from the robot base axis (m)",
                 fontsize=FONT + 2)  # fmt: skip
    ax.autoscale_view()


def _elevation(ax, doc: LayoutDoc, fr: _Frames, axis: int) -> None:
    """Elevation along a table axis: axis=1 front view (horizontal: table y), axis=0 side view (table x)."""
    from matplotlib.patches import Rectangle

    t = doc.item("table")
    half = fr.half[axis]
    sign = -1.0 if axis == 1 else 1.0  # front view: the robot's left on the left of the page
    ax.add_patch(Rectangle((-half, -t.size_m[2]), 2 * half, t.size_m[2], fc="#e8dcc8", ec="black", lw=1.0))
    ax.axhline(0.0, color="black", lw=0.8)
    obstacles = sorted(doc.of_kind("obstacle"), key=lambda it: -it.height_above_table_m)
    placed: list[float] = []
    labels, names = [], []
    max_top = max([it.height_above_table_m for it in obstacles] or [0.1])
    for it in obstacles:
        lo, hi = fr.table_aabb(it)
        bottom, top = it.bottom_above_table_m, it.height_above_table_m
        x0, x1 = sorted((sign * lo[axis], sign * hi[axis]))
        ax.add_patch(Rectangle((x0, bottom), x1 - x0, top - bottom, fc=tuple(it.rgba or (1, 0, 1, 1))[:3],
                               alpha=0.45, ec="black", lw=0.8))  # fmt: skip
        # Height arrow at the box's centre, moved aside when another box already has one there.
        x, shifts = (x0 + x1) / 2.0, 0
        while any(abs(x - px) < 0.06 for px in placed):
            x, shifts = x + 0.07, shifts + 1
        placed.append(x)
        labels.append(_dim(ax, (x, bottom), (x, top), f"{it.name}: {_fmt(top - bottom)} tall"))
        # A shifted arrow's label goes up by two text lines (in points: independent of the scale).
        leader = dict(arrowstyle="-", color="grey", lw=0.4) if shifts else None
        names.append(ax.annotate(f"{it.name}\n{_fmt(top)} m", xy=(x, top), xytext=(0, 3 + 2.6 * FONT * shifts),
                                 textcoords="offset points", fontsize=FONT, ha="center", va="bottom",
                                 arrowprops=leader))  # fmt: skip
    ref = "right edge" if axis == 1 else "near edge"
    ax.set_xlabel(
        f"{'-y' if axis == 1 else 'x'} in the table frame, m from the table centre (table {ref} at "
        f"{_fmt(sign * -half)})", fontsize=FONT + 1,
    )  # fmt: skip
    ax.set_ylabel("height above the table top, m", fontsize=FONT + 1)
    ax.tick_params(labelsize=FONT)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_aspect("auto")  # the sheet says "not to scale": the width gives the labels room
    view = "Front elevation (from behind the robot)" if axis == 1 else "Side elevation (from the robot's right)"
    ax.set_title(f"{view}: obstacle heights above the table top", fontsize=FONT + 2)
    ax.set_xlim(-half - 0.08, half + 0.12)
    ax.set_ylim(-min(t.size_m[2], 0.15), max_top * 1.25 + 0.1)
    declutter(ax, labels, fixed=names)


def _numbers_table(ax, doc: LayoutDoc, fr: _Frames) -> None:
    hx, hy = fr.half
    header = ["item", "size w x d x h", "centre x, y, z\n(base frame)", "yaw\n(base)", "centre from\nnear edge",
              "centre from\nright edge", "near face from\nnear edge", "right face from\nright edge",
              "bottom / top\nabove table"]  # fmt: skip
    widths = [0.11, 0.15, 0.17, 0.07, 0.095, 0.095, 0.105, 0.105, 0.10]
    rows = []
    for it in doc.items:
        if it.kind in ("table", "goal_air_volume"):
            continue
        lo, hi = fr.table_aabb(it)
        ct = fr.to_table(it.center_m)
        rows.append([
            it.name, " x ".join(_fmt(v) for v in it.size_m), ", ".join(_fmt(v) for v in it.center_m),
            f"{it.yaw_deg:.1f} deg", _fmt(ct[0] + hx), _fmt(ct[1] + hy), _fmt(lo[0] + hx), _fmt(lo[1] + hy),
            f"{_fmt(it.bottom_above_table_m)} / {_fmt(it.height_above_table_m)}",
        ])  # fmt: skip
    ax.axis("off")
    tab = ax.table(cellText=rows, colLabels=header, colWidths=widths, loc="upper center", cellLoc="center")
    tab.auto_set_font_size(False)
    tab.set_fontsize(FONT)
    tab.scale(1.0, 1.3)
    for col in range(len(header)):
        tab[0, col].set_height(tab[0, col].get_height() * 1.8)  # two-line headers


def sheet_figure(doc: LayoutDoc):
    """The measurement sheet as a matplotlib Figure (not shown; caller saves it)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fr = _Frames(doc)
    fig = Figure(figsize=A3_LANDSCAPE_IN)
    FigureCanvasAgg(fig)  # a renderer to measure labels with (declutter)
    gs = fig.add_gridspec(3, 2, width_ratios=(1.2, 1.0), height_ratios=(1.0, 1.0, 0.6),
                          left=0.05, right=0.98, top=0.93, bottom=0.02, hspace=0.25, wspace=0.1)  # fmt: skip
    _top_view(fig.add_subplot(gs[0:2, 0]), doc, fr)
    _elevation(fig.add_subplot(gs[0, 1]), doc, fr, axis=1)
    _elevation(fig.add_subplot(gs[1, 1]), doc, fr, axis=0)
    _numbers_table(fig.add_subplot(gs[2, 0]), doc, fr)
    src, m = doc.source, doc.mounting
    fig.suptitle(
        f"coher-kit Franka layout: '{src.curriculum_name}' stage {src.stage_index} '{src.stage_name}'   "
        f"(all lengths in metres, boxes are FULL sizes; not to scale, use the numbers)",
        fontsize=FONT + 5, weight="bold",
    )
    notes = [
        f"Source: {src.curriculum_path}",
        f"sha256 {src.curriculum_sha256}",
        f"Frame {BASE_FRAME}: {doc.frame['definition']}.",
        f"Mounting (Franka base in the table frame): x={m.x_m}, y={m.y_m}, z={m.z_m}, "
        f"yaw={m.yaw_deg} deg  (--mount {m.mount_option}).",
        "Table frame: origin at the centre of the table top, +x away from the robot, +y to its left.",
    ]
    notes += ["", "WARNINGS:" if doc.warnings else "No warnings (reach, below the table)."]
    notes += list(doc.warnings)
    note_ax = fig.add_subplot(gs[2, 1])
    note_ax.axis("off")
    wrapped = "\n".join(textwrap.fill(line, 95) if line else "" for line in notes)
    note_ax.text(0.0, 1.0, wrapped, fontsize=FONT, va="top", ha="left", transform=note_ax.transAxes)
    return fig


# the sheet's formats and the metadata that would carry a date
SHEET_FORMATS = (("svg", {"Date": None}), ("pdf", {"CreationDate": None, "ModDate": None}))


def sheet_files(doc: LayoutDoc, out_dir: str | os.PathLike) -> list[Path]:
    """The files write_sheet writes, in its order."""
    return [Path(out_dir) / f"sheet.{ext}" for ext, _ in SHEET_FORMATS]


def write_sheet(doc: LayoutDoc, out_dir: str | os.PathLike) -> list[Path]:
    """Write sheet.svg and sheet.pdf into out_dir (atomically, without dates: same input, same bytes)."""
    import matplotlib

    fig = sheet_figure(doc)
    written = []
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "coher-kit"}):
        for path, (ext, meta) in zip(sheet_files(doc, out_dir), SHEET_FORMATS):
            buf = io.BytesIO()
            fig.savefig(buf, format=ext, metadata=meta)
            written.append(write_atomic(path, buf.getvalue()))
    return written
