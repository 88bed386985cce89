"""A small TOML writer for tire definitions (tomllib only reads): tables, arrays of
tables, arrays of numbers, strings and inline tables, floats written by ``repr`` so that
they read back bit for bit.

>>> text = dumps({"tire": {"name": "x", "size": "225/45 R17"},
...               "materials": {"tread": {"E1": 1.5e8, "density": 1250.0}},
...               "regions": [{"name": "tread", "points": [[0.0, 0.9], [1.0, 0.9]],
...                            "layers": [{"material": "tread", "thickness": 0.01}]}]})
>>> import tomllib
>>> tomllib.loads(text)["regions"][0]["layers"][0]["thickness"]
0.01
>>> print(dumps({"a": {"b.c": 1, "d": True}}))
[a]
"b.c" = 1
d = true
<BLANKLINE>
"""
import math
import re

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def key(k):
    """A TOML key: bare when it may be, else a basic string."""
    k = str(k)
    return k if _BARE.match(k) else string(k)


def string(s):
    out = str(s).replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t")
    return f'"{out}"'


def value(v):
    """A TOML value: bool, int, float (``repr``; inf and nan as TOML has them), str,
    list (inline array), dict (inline table)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{key(k)} = {value(x)}" for k, x in v.items()) + " }"
    if hasattr(v, "item"):          # numpy scalars
        return value(v.item())
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")


def _is_table_array(v):
    return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)


def _body(table, path, lines, inline_arrays):
    """Scalars (and inline arrays) of ``table`` first, then its sub-tables and arrays of tables."""
    subs = []
    for k, v in table.items():
        if isinstance(v, dict) or (_is_table_array(v) and not inline_arrays):
            subs.append((k, v))
            continue
        if _is_table_array(v):          # an array of tables inside an array-of-tables element: inline
            lines.append(f"{key(k)} = [")
            lines.extend(f"  {value(x)}," for x in v)
            lines.append("]")
        else:
            lines.append(f"{key(k)} = {value(v)}")
    for k, v in subs:
        name = path + [key(k)]
        if isinstance(v, dict):
            if v and all(isinstance(x, dict) for x in v.values()):
                _body(v, name, lines, inline_arrays)        # only sub-tables: no header of its own
                continue
            lines.append("")
            lines.append("[" + ".".join(name) + "]")
            _body(v, name, lines, inline_arrays)
        else:
            for item in v:
                lines.append("")
                lines.append("[[" + ".".join(name) + "]]")
                _body(item, name, lines, True)


def dumps(data, header=""):
    """The TOML text of the dict ``data``; ``header`` (lines) is written first as comments."""
    head = [f"# {h}".rstrip() for h in header.splitlines()] if header else []
    lines = []
    _body(data, [], lines, False)
    while lines and lines[0] == "":
        lines.pop(0)
    return "\n".join(head + ([""] if head else []) + lines) + "\n"
