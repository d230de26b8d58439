"""Take the controller out of Python: FLL and FIS files, C code and FMUs.

``export(source, fmt, out)`` (and ``abslab export --format FMT SOURCE --out DIR``) writes

- ``fll``: the TS network as a fuzzylite engine (:mod:`abslab.interop.fuzzy_files`);
- ``fis``: the same as a MATLAB Fuzzy Logic Toolbox FIS file;
- ``c``: the whole slip-control scheme as C99, learning and frozen
  (:mod:`abslab.interop.export.c_code`);
- ``fmu``: FMI 2.0 co-simulation units of the plant and of the controller
  (:mod:`abslab.interop.export.fmu`, needs ``abslab[fmi]``; Python runs inside them);
- ``fmu-c``: native FMI 2.0 co-simulation units of the controller compiled from the C
  export (:mod:`abslab.interop.export.fmu_native`; needs a C compiler and, for FMI's
  headers, ``abslab[fmi]``; no Python at run time).

``source`` is a scenario (built-in name, TOML path or dict: the controller as configured) or
a saved run's folder (the network as trained at the run's end); see
:mod:`abslab.interop.export.source`.  :func:`import_network` reads an FLL or FIS file back into a
network, so a FIS designed elsewhere can be the initial network of a scenario.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from abslab.errors import ConfigError
from abslab.interop.export.c_code import c_identifier, generate, write_c
from abslab.interop.export.source import ControllerSource, load_source
from abslab.interop.fuzzy_files import (
    FuzzyNetwork,
    check_ranges,
    from_fis,
    from_fll,
    import_network,
    operating_ranges,
    to_fis,
    to_fll,
)


@dataclass(frozen=True)
class Exporter:
    """One export format: its name, what it needs, and how it writes.

    Attributes
    ----------
    name
        The ``--format`` value.
    description
        One line for ``abslab export --help`` and the docs.
    needs_network
        Whether it exports the neuro-fuzzy network only (FLL, FIS) rather than the whole
        slip-control scheme; only these formats take input ranges (``--range``).
    write
        ``write(source, out) -> files``.
    extra
        The optional dependency it needs (``"fmi"``), if any.
    """

    name: str
    description: str
    needs_network: bool
    write: Callable[[ControllerSource, Path], list[Path]]
    extra: str | None = None


EXPORTERS: dict[str, Exporter] = {}


def register_exporter(exporter: Exporter) -> Exporter:
    """Add an export format (once per name); :func:`export` and the CLI read the registry."""
    if exporter.name in EXPORTERS:
        raise ValueError(f"export format {exporter.name!r} is registered already")
    EXPORTERS[exporter.name] = exporter
    return exporter


def fuzzy_network(src: ControllerSource, fmt: str) -> FuzzyNetwork:
    """The source's network with its scaling and input ranges, for the FLL/FIS writers."""
    net = src.require_network(f"export to {fmt}")
    law = net.law
    e_range, de_range = operating_ranges(src.config.derivative_tf, src.Ts)
    ranges = (src.ranges.get("e", e_range), src.ranges.get("de", de_range))
    return FuzzyNetwork(net.layout, net.theta0, net.e_scale, net.de_scale,
                        name=c_identifier(src.name), output_bound=law.B_f, ranges=ranges)


def _fuzzy_writer(fmt: str) -> Callable[[ControllerSource, Path], list[Path]]:
    def write(src: ControllerSource, out: Path) -> list[Path]:
        from abslab.core.result import atomic_write, prepare_output_dir

        net = fuzzy_network(src, fmt)
        d = prepare_output_dir(out)
        path = d / f"{c_identifier(src.name)}.{fmt}"
        text = to_fll(net) if fmt == "fll" else to_fis(net)
        atomic_write(path, lambda tmp: tmp.write_text(text))
        return [path]
    return write


def _write_fmus(src: ControllerSource, out: Path) -> list[Path]:
    from abslab.interop.export.fmu import write_fmus

    return write_fmus(src, out)


def _write_native_fmus(src: ControllerSource, out: Path) -> list[Path]:
    from abslab.interop.export.fmu_native import write_native_fmus

    return write_native_fmus(src, out)


register_exporter(Exporter("fll", "the TS network as a fuzzylite engine", True,
                           _fuzzy_writer("fll")))
register_exporter(Exporter("fis", "the TS network as a MATLAB Fuzzy Logic Toolbox FIS file",
                           True, _fuzzy_writer("fis")))
register_exporter(Exporter("c", "the whole slip-control scheme as C99 (learning and frozen)",
                           False, write_c))
register_exporter(Exporter("fmu", "FMI 2.0 co-simulation units of the plant and the "
                           "controller", False, _write_fmus, extra="fmi"))
register_exporter(Exporter("fmu-c", "native FMI 2.0 co-simulation units of the controller, "
                           "compiled from the C export (no Python at run time)", False,
                           _write_native_fmus, extra="fmi"))
#: The formats of :func:`export` (the registry's at import; :data:`EXPORTERS` is live).
FORMATS = tuple(EXPORTERS)


def export(source: str | Path | dict[str, Any] | ControllerSource, fmt: str,
           out: str | Path, *, ranges: dict[str, tuple[float, float]] | None = None,
           wheel: str | None = None) -> list[Path]:
    """Export ``source``'s controller as ``fmt`` into the folder ``out``; returns the files.

    ``ranges`` sets the FIS/FLL input ranges (``{"e": (lo, hi), "de": (lo, hi)}``); by
    default they are the inputs' physical ranges (:mod:`abslab.interop.fuzzy_files`).
    ``wheel``: the wheel whose trained network a car's saved run exports (``fl``, ...).
    """
    if fmt not in EXPORTERS:
        raise ConfigError(f"format = {fmt!r}: must be one of {', '.join(EXPORTERS)}")
    checked = check_ranges(ranges)
    if checked and not EXPORTERS[fmt].needs_network:  # they were ignored, silently
        takes = [n for n, e in EXPORTERS.items() if e.needs_network]
        raise ConfigError(f"range {', '.join(checked)}: only the network formats "
                          f"({', '.join(takes)}) take input ranges; format = {fmt!r} has none")
    src = source if isinstance(source, ControllerSource) else load_source(source, wheel=wheel)
    if src.config.production is not None and not EXPORTERS[fmt].needs_network:
        # the C and FMU forms are the bare scheme's: the layers would be dropped silently
        raise ConfigError(f"controller.production: format = {fmt!r} writes the paper's bare "
                          "scheme, and the production layers (abslab.core.controllers."
                          "supervisor) have no form in it yet; export a controller without "
                          "them (the preset 'pid' or 'neurofuzzy'), or the network alone "
                          "(fll, fis)")
    if checked:
        src = dataclasses.replace(src, ranges={**src.ranges, **checked})
    return EXPORTERS[fmt].write(src, Path(out))


__all__ = [
    "EXPORTERS",
    "FORMATS",
    "ControllerSource",
    "Exporter",
    "FuzzyNetwork",
    "export",
    "from_fis",
    "from_fll",
    "fuzzy_network",
    "generate",
    "import_network",
    "load_source",
    "register_exporter",
    "to_fis",
    "to_fll",
    "write_c",
]
