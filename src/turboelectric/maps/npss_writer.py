"""Write turbomachinery maps in the NPSS / T-MATS text table format, the inverse of
`turboelectric.maps.npss.read_npss_map`: a map's tables and design scalars as the text
that reader accepts, every float written so that it reads back exactly.
"""

from pathlib import Path

import numpy as np

from turboelectric.maps.types import CompressorMap, TurbineMap

__all__ = ["format_npss_map", "write_npss_map"]


def _fmt(v):
    # repr round-trips a float64 exactly and keeps tabulated values as short as they were.
    return repr(float(v))


def _array_lines(label, values, indent, per_line):
    head = f"{indent}{label} = {{ "
    pad = " " * len(head)
    chunks = [", ".join(_fmt(v) for v in values[k:k + per_line])
              for k in range(0, len(values), per_line)]
    lines = [head + chunks[0]]
    for c in chunks[1:]:
        lines[-1] += ","
        lines.append(pad + c)
    lines[-1] += " }"
    return lines


def _table_lines(tname, args, axes, values, out_name, selector, indent, per_line):
    """Lines of one table; `selector` = (arg, value) adds a single-valued outer level."""
    sig = ", ".join(f"real {a}" for a in ([selector[0]] if selector else []) + list(args))
    lines = [f"{indent}Table {tname}({sig}) {{"]
    inner = indent + "  "
    if selector:
        lines.append(f"{inner}{selector[0]} = {_fmt(selector[1])} {{")
        inner += "  "
    width = max(len(args[1]), len(out_name))
    for k, key in enumerate(axes[0]):
        lines.append(f"{inner}{args[0]} = {_fmt(key)} {{")
        lines += _array_lines(args[1].ljust(width), axes[1], inner + "  ", per_line)
        lines += _array_lines(out_name.ljust(width), values[k], inner + "  ", per_line)
        lines.append(f"{inner}}}")
    if selector:
        lines.append(f"{indent}  }}")
    lines.append(f"{indent}}}")
    return lines


def format_npss_map(m: CompressorMap | TurbineMap, *, alpha=None, comments=(),
                    per_line=8) -> str:
    """NPSS-format text of a map (the inverse of `read_npss_map`).

    alpha: if given, the tables get a single-valued outer `alphaMap` level at this vane angle
        [deg] and the attribute block an `alphaMapDes`, as in NPSS files.
    comments: extra free-text header lines (written as `//` comments after the metadata).
    per_line: numbers per line before an array continues on the next line.
    """
    out = [f"// name = {m.name}"]
    out += [f"// provenance = {p}" for p in m.provenance.splitlines()]
    out += [f"// {c}" if c else "//" for c in comments]
    sel = ("alphaMap", alpha) if alpha is not None else None
    if isinstance(m, CompressorMap):
        out.append("Subelement CompressorRlineMap S_map {")
        if alpha is not None:
            out.append(f"  alphaMapDes = {_fmt(alpha)};")
        out += [f"  NcMapDes = {_fmt(m.NcMap_des)};",
                f"  RlineMapDes = {_fmt(m.RlineMap_des)};",
                f"  RlineStall = {_fmt(m.Rline_stall)};"]
        args, axes = ("NcMap", "RlineMap"), (m.Nc, m.Rline)
        tables = (("TB_Wc", "WcMap", m.Wc), ("TB_PR", "PRmap", m.PR), ("TB_eff", "effMap", m.eff))
    elif isinstance(m, TurbineMap):
        out.append("Subelement TurbinePRmap S_map {")
        if alpha is not None:
            out.append(f"  alphaMapDes = {_fmt(alpha)};")
        out += [f"  NpMapDes = {_fmt(m.NcMap_des)};",
                f"  PRmapDes = {_fmt(m.PRmap_des)};"]
        args, axes = ("NpMap", "PRmap"), (m.Nc, m.PR)
        tables = (("TB_Wp", "WpMap", m.Wp), ("TB_eff", "effMap", m.eff))
    else:
        raise TypeError(f"expected a CompressorMap or TurbineMap, got {type(m).__name__}")
    for tname, out_name, values in tables:
        out.append("")
        out += _table_lines(tname, args, axes, np.asarray(values), out_name, sel, "  ",
                            per_line)
    out.append("}")
    return "\n".join(out) + "\n"


def write_npss_map(m: CompressorMap | TurbineMap, path, **kwargs) -> None:
    """Write `format_npss_map(m, **kwargs)` to `path`."""
    Path(path).write_text(format_npss_map(m, **kwargs))
