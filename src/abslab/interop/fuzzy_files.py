"""The TS network as a fuzzylite FLL file or a MATLAB FIS file, and back.

Written by ``abslab export --format fll|fis``; read by :func:`import_network`, and by a
scenario's ``controller.network.initial = "my.fis"``, so a network designed in MATLAB or
fuzzylite can be the one the scheme starts learning from.

Both formats describe the same zero-order Takagi-Sugeno system: two inputs with Gaussian
memberships, one constant consequent per rule, product conjunction and weighted-average
defuzzification, τn = Σ f_ij W_ij / Σ W_ij.  Conventions, all chosen so that a FIS or FLL
engine evaluated on the *physical* inputs gives abslab's τn:

- **Inputs in physical units.** The exported inputs are ``e`` = λd − λ and ``de`` = ė
  [1/s]; abslab's network sees x1 = e / e_scale, x2 = ė / de_scale.  A membership
  exp(−((x1 − c)/σ)²) on x1 is exp(−((e − e_scale c)/(e_scale σ))²) on e, so the file's
  centre is e_scale·c.
- **Width.** Both formats' Gaussian is exp(−(x − c)²/(2 s²)), so s = e_scale·σ/√2.
- **Full precision.** Centres and widths are written with 25 significant digits, computed in
  decimal arithmetic from the exact binary values; reading them back (also in decimal) and
  dividing by the scale gives the original doubles bit for bit, so export → import is exact.
  Consequents are written as Python's shortest exact repr.  Other tools read the 25 digits
  to the nearest double, which is as close as a double can be.
- **Scaling recorded.** The scales are written in a comment line (``# abslab: e_scale = ...``
  in FLL, ``% abslab: ...`` before ``[System]`` in FIS); a file without one (designed
  elsewhere) is imported with the scales the caller gives (default 0.2 and 5, the network's
  defaults).
- **Ranges.** An input's range is where the controller's input can physically be, widened
  where needed to hold every centre ± 3 widths: the slip and its reference lie in [0, 1],
  so e ∈ [−1, 1]; ė is e's backward difference through the first-order filter of time
  constant T_f, a positive-weight average whose partial sums are differences of e, so
  |ė| ≤ 2 / (T_f + Ts) (:func:`operating_ranges`; 800 1/s for the paper's T_f = 2 ms and
  Ts = 0.5 ms).  Octave's ``evalfis`` refuses a whole input matrix when one row is outside
  ``Range`` and MATLAB warns on each such row, so narrower ranges (the centres ± 3 widths
  written before) made the tools reject the controller's own inputs.  ``ranges=`` sets them
  (``abslab export --range e=LO,HI``).  The output range is ±B_f (the learning law's
  consequent bound).  Far from every centre (about 27 widths) a double-precision Gaussian
  underflows to 0 and no rule fires in either tool, where abslab's shifted softmax still
  gives the nearest rules' output: inside the physical ranges this does not happen on the
  recorded runs, which the tests evaluate in Octave.
- **Files of other tools.** What fuzzylite writes (rule indices as ``1.000``, its own
  ``OrMethod``/``ImpMethod``/``AggMethod``, which a Sugeno system with weighted-average
  defuzzification does not use) and what Octave's ``writefis`` writes (no abslab comment:
  the scales are the caller's or the defaults) import too.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from decimal import Decimal, localcontext
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from abslab.core.fuzzy import Layout
from abslab.core.params import check_regular_file
from abslab.errors import ConfigError

Array = NDArray[np.float64]

DIGITS = 25
INPUTS = ("e", "de")
OUTPUT = "tau_n"
DEFAULT_SCALES = (0.2, 5.0)


@dataclass(frozen=True)
class FuzzyNetwork:
    """A TS network with its input scaling, as the file formats carry it."""

    layout: Layout
    theta: Array
    e_scale: float
    de_scale: float
    name: str = "abslab_ts"
    output_bound: float = 100.0
    #: ``(lo, hi)`` of ``e`` and of ``de`` in the file; ``None``: the centres ± 3 widths.
    ranges: tuple[tuple[float, float], tuple[float, float]] | None = None

    def range_of(self, k: int, centres: list[tuple[str, str]]) -> tuple[float, float]:
        """Input ``k``'s range: :attr:`ranges`' (widened to hold the memberships), else theirs."""
        lo, hi = _range(centres)
        if self.ranges is None:
            return lo, hi
        r_lo, r_hi = self.ranges[k]
        return min(lo, float(r_lo)), max(hi, float(r_hi))

    def physical(self) -> tuple[list[list[tuple[str, str]]], list[str]]:
        """Per input, (centre, std) strings in physical units; the consequents' strings."""
        ca, sa, cb, sb, f = self.layout.split(self.theta)
        mfs = []
        for c, s, scale in ((ca, sa, self.e_scale), (cb, sb, self.de_scale)):
            mfs.append([(_dec(Decimal(float(scale)) * Decimal(float(ci))),
                         _dec(Decimal(float(scale)) * Decimal(float(si)) / _sqrt2()))
                        for ci, si in zip(c, s, strict=True)])
        return mfs, [repr(float(v)) for v in f.ravel()]


def _sqrt2() -> Decimal:
    with localcontext() as ctx:
        ctx.prec = 60
        return Decimal(2).sqrt()


def _dec(x: Decimal) -> str:
    with localcontext() as ctx:
        ctx.prec = DIGITS
        y = +x
        return "0" if y.is_zero() else str(y)  # not "0E-54"


def operating_ranges(derivative_tf: float, Ts: float) -> tuple[tuple[float, float],
                                                                tuple[float, float]]:
    """Where e and ė can physically be: e ∈ [−1, 1], |ė| ≤ 2 / (T_f + Ts) (module docs)."""
    bound = 2.0 / (float(derivative_tf) + float(Ts))
    return (-1.0, 1.0), (-bound, bound)


def check_ranges(ranges: dict[str, tuple[float, float]] | None
                 ) -> dict[str, tuple[float, float]]:
    """``{"e": (lo, hi), "de": (lo, hi)}`` checked: names from :data:`INPUTS`, finite, lo < hi."""
    out: dict[str, tuple[float, float]] = {}
    for name, pair in (ranges or {}).items():
        if name not in INPUTS:
            raise ConfigError(f"range {name!r}: must be one of {', '.join(INPUTS)}")
        try:
            lo, hi = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise ConfigError(f"range {name} = {pair!r}: must be two numbers LO,HI") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ConfigError(f"range {name} = {lo!r},{hi!r}: must be finite with LO < HI")
        out[name] = (lo, hi)
    return out


def _to_theta_value(text: str, scale: float, width: bool) -> float:
    with localcontext() as ctx:
        ctx.prec = 60
        v = Decimal(text) / Decimal(float(scale))
        if width:
            v = v * _sqrt2()
        return float(v)


def _range(centres: list[tuple[str, str]]) -> tuple[float, float]:
    lo = min(float(c) - 3 * float(s) for c, s in centres)
    hi = max(float(c) + 3 * float(s) for c, s in centres)
    return lo, hi


# --- FLL --------------------------------------------------------------------------------------

def to_fll(net: FuzzyNetwork) -> str:
    """The network as a fuzzylite FLL engine (inputs ``e``, ``de``; output ``tau_n``)."""
    mfs, fs = net.physical()
    lines = [f"# abslab: e_scale = {net.e_scale!r}, de_scale = {net.de_scale!r}; "
             f"I = {net.layout.I}, J = {net.layout.J}",
             f"Engine: {net.name}",
             "  description: abslab's Takagi-Sugeno network tau_n(e, de); inputs in physical "
             "units (slip error, its rate in 1/s)"]
    for k, (var, centres) in enumerate(zip(INPUTS, mfs, strict=True)):
        lo, hi = net.range_of(k, centres)
        lines += [f"InputVariable: {var}", "  enabled: true", f"  range: {lo!r} {hi!r}",
                  "  lock-range: false"]
        lines += [f"  term: m{k} Gaussian {c} {s}" for k, (c, s) in enumerate(centres)]
    b = net.output_bound
    lines += [f"OutputVariable: {OUTPUT}", "  enabled: true", f"  range: {-b!r} {b!r}",
              "  lock-range: false", "  aggregation: none",
              "  defuzzifier: WeightedAverage TakagiSugeno", "  default: nan",
              "  lock-previous: false"]
    I, J = net.layout.I, net.layout.J
    lines += [f"  term: f{i}_{j} Constant {fs[i * J + j]}" for i in range(I) for j in range(J)]
    lines += ["RuleBlock: rules", "  enabled: true", "  conjunction: AlgebraicProduct",
              "  disjunction: none", "  implication: none", "  activation: General"]
    lines += [f"  rule: if {INPUTS[0]} is m{i} and {INPUTS[1]} is m{j} then {OUTPUT} is f{i}_{j}"
              for i in range(I) for j in range(J)]
    return "\n".join(lines) + "\n"


_SCALES = re.compile(r"abslab:\s*e_scale\s*=\s*([^,\s]+),\s*de_scale\s*=\s*([^;\s]+)")


def _scales(text: str, e_scale: float | None, de_scale: float | None) -> tuple[float, float]:
    m = _SCALES.search(text)
    es = e_scale if e_scale is not None else (float(m.group(1)) if m else DEFAULT_SCALES[0])
    ds = de_scale if de_scale is not None else (float(m.group(2)) if m else DEFAULT_SCALES[1])
    for field, v in (("e_scale", es), ("de_scale", ds)):
        if not (math.isfinite(v) and v > 0):
            raise ConfigError(f"network.{field} = {v!r}: must be a finite number > 0")
    return es, ds


def _assemble(where: str, terms: list[list[tuple[str, str, str]]],
              consequents: dict[tuple[int, int], str], es: float, ds: float,
              name: str) -> FuzzyNetwork:
    """Build θ from the parsed memberships (per input: term name, centre, std text) and rules."""
    if len(terms) != 2:
        raise ConfigError(f"{where}: {len(terms)} input variables; abslab's network has 2")
    I, J = len(terms[0]), len(terms[1])
    if I < 1 or J < 1:
        raise ConfigError(f"{where}: every input needs at least one Gaussian term")
    if len(consequents) != I * J:
        raise ConfigError(f"{where}: {len(consequents)} rules; a complete {I}x{J} grid needs "
                          f"{I * J} (one per pair of terms)")
    layout = Layout(I, J)
    theta = np.empty(layout.size)
    ca, sa, cb, sb, f = layout.split(theta)
    for arr_c, arr_s, t, scale in ((ca, sa, terms[0], es), (cb, sb, terms[1], ds)):
        for k, (_, c, s) in enumerate(t):
            arr_c[k] = _to_theta_value(c, scale, False)
            arr_s[k] = _to_theta_value(s, scale, True)
            if not arr_s[k] > 0:
                raise ConfigError(f"{where}: term {t[k][0]} has width {s}: must be > 0")
    for (i, j), v in consequents.items():
        f[i, j] = float(v)
    if not np.all(np.isfinite(theta)):
        raise ConfigError(f"{where}: every parameter must be finite")
    return FuzzyNetwork(layout, theta, es, ds, name)


def from_fll(text: str, *, e_scale: float | None = None, de_scale: float | None = None,
             where: str = "FLL") -> FuzzyNetwork:
    """Read an FLL engine of the shape :func:`to_fll` writes (any term and variable names)."""
    es, ds = _scales(text, e_scale, de_scale)
    name, section = "abslab_ts", ""
    terms: list[list[tuple[str, str, str]]] = []
    outs: dict[str, str] = {}
    rules: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        key, _, rest = line.partition(":")
        rest = rest.strip()
        if key == "Engine":
            name = rest or name
        elif key in ("InputVariable", "OutputVariable", "RuleBlock"):
            section = key
            if key == "InputVariable":
                terms.append([])
        elif key == "term" and section == "InputVariable":
            parts = rest.split()
            if len(parts) != 4 or parts[1] != "Gaussian":
                raise ConfigError(f"{where}: term {rest!r}: abslab imports Gaussian input "
                                  "terms only ('term: NAME Gaussian CENTRE STD')")
            terms[-1].append((parts[0], parts[2], parts[3]))
        elif key == "term" and section == "OutputVariable":
            parts = rest.split()
            if len(parts) != 3 or parts[1] != "Constant":
                raise ConfigError(f"{where}: term {rest!r}: abslab imports constant "
                                  "consequents only ('term: NAME Constant VALUE')")
            outs[parts[0]] = parts[2]
        elif key == "rule":
            rules.append(rest)
    return _assemble(where, terms, _fll_rules(where, rules, terms, outs), es, ds, name)


_FLL_RULE = re.compile(r"^if\s+(\S+)\s+is\s+(\S+)\s+and\s+(\S+)\s+is\s+(\S+)\s+then\s+(\S+)"
                       r"\s+is\s+(\S+)\s*$")


def _fll_rules(where: str, rules: list[str], terms: list[list[tuple[str, str, str]]],
               outs: dict[str, str]) -> dict[tuple[int, int], str]:
    index = [{t[0]: k for k, t in enumerate(ts)} for ts in terms]
    cons: dict[tuple[int, int], str] = {}
    for r in rules:
        m = _FLL_RULE.match(r)
        if m is None or m.group(6) not in outs or len(index) != 2 \
                or m.group(2) not in index[0] or m.group(4) not in index[1]:
            raise ConfigError(f"{where}: rule {r!r}: expected 'if IN1 is TERM and IN2 is TERM "
                              "then OUT is CONSTANT' over the declared terms")
        cons[(index[0][m.group(2)], index[1][m.group(4)])] = outs[m.group(6)]
    return cons


# --- MATLAB FIS -------------------------------------------------------------------------------

def to_fis(net: FuzzyNetwork) -> str:
    """The network as a MATLAB Fuzzy Logic Toolbox FIS file (type sugeno)."""
    mfs, fs = net.physical()
    I, J = net.layout.I, net.layout.J
    lines = [f"% abslab: e_scale = {net.e_scale!r}, de_scale = {net.de_scale!r}; "
             f"I = {I}, J = {J}",
             "[System]", f"Name='{net.name}'", "Type='sugeno'", "Version=2.0", "NumInputs=2",
             "NumOutputs=1", f"NumRules={I * J}", "AndMethod='prod'", "OrMethod='probor'",
             "ImpMethod='prod'", "AggMethod='sum'", "DefuzzMethod='wtaver'", ""]
    for n, (var, centres) in enumerate(zip(INPUTS, mfs, strict=True), start=1):
        lo, hi = net.range_of(n - 1, centres)
        lines += [f"[Input{n}]", f"Name='{var}'", f"Range=[{lo!r} {hi!r}]",
                  f"NumMFs={len(centres)}"]
        lines += [f"MF{k + 1}='m{k}':'gaussmf',[{s} {c}]" for k, (c, s) in enumerate(centres)]
        lines.append("")
    b = net.output_bound
    lines += ["[Output1]", f"Name='{OUTPUT}'", f"Range=[{-b!r} {b!r}]", f"NumMFs={I * J}"]
    lines += [f"MF{i * J + j + 1}='f{i}_{j}':'constant',[{fs[i * J + j]}]"
              for i in range(I) for j in range(J)]
    lines += ["", "[Rules]"]
    lines += [f"{i + 1} {j + 1}, {i * J + j + 1} (1) : 1" for i in range(I) for j in range(J)]
    return "\n".join(lines) + "\n"


_FIS_MF = re.compile(r"^MF(\d+)\s*=\s*'([^']*)'\s*:\s*'([^']*)'\s*,\s*\[([^\]]*)\]\s*$")
# indices as integers (MATLAB, Octave) or as fuzzylite writes them (``1.000``)
_INT = r"(-?\d+(?:\.0*)?)"
_FIS_RULE = re.compile(rf"^{_INT}\s+{_INT}\s*,\s*{_INT}\s*\(([^)]*)\)\s*:\s*{_INT}\s*$")


def from_fis(text: str, *, e_scale: float | None = None, de_scale: float | None = None,
             where: str = "FIS") -> FuzzyNetwork:
    """Read a sugeno FIS of the shape :func:`to_fis` writes (gaussmf inputs, constant MFs)."""
    es, ds = _scales(text, e_scale, de_scale)
    name, section = "abslab_ts", ""
    terms: list[list[tuple[str, str, str]]] = []
    outs: list[str] = []
    rules: list[str] = []
    system: dict[str, str] = {}
    for raw in text.splitlines():
        line = raw.split("%", 1)[0].strip()
        if not line:
            continue
        if line.startswith("["):
            section = line.strip("[]")
            if section.startswith("Input"):
                terms.append([])
            continue
        if section == "Rules":
            rules.append(line)
            continue
        key, _, val = line.partition("=")
        key, val = key.strip(), val.strip()
        if section == "System":
            system[key] = val.strip("'")
        elif key.startswith("MF"):
            m = _FIS_MF.match(line)
            if m is None:
                raise ConfigError(f"{where}: {line!r}: expected MFn='NAME':'TYPE',[PARAMS]")
            params = m.group(4).split()
            if section.startswith("Input"):
                if m.group(3) != "gaussmf" or len(params) != 2:
                    raise ConfigError(f"{where}: {line!r}: abslab imports gaussmf input "
                                      "memberships only ([SIGMA CENTRE])")
                terms[-1].append((m.group(2), params[1], params[0]))
            elif section.startswith("Output"):
                if m.group(3) != "constant" or len(params) != 1:
                    raise ConfigError(f"{where}: {line!r}: abslab imports constant "
                                      "consequents only")
                outs.append(params[0])
    name = system.get("Name", name)
    for key, want in (("Type", "sugeno"), ("AndMethod", "prod"), ("DefuzzMethod", "wtaver")):
        if system.get(key, want) != want:
            raise ConfigError(f"{where}: {key} = {system[key]!r}: abslab's network needs {want!r}")
    cons: dict[tuple[int, int], str] = {}
    for r in rules:
        m = _FIS_RULE.match(r)
        if m is None or float(m.group(5)) != 1.0 or float(m.group(4)) != 1.0:
            raise ConfigError(f"{where}: rule {r!r}: expected 'A B, OUT (1) : 1' (AND, weight 1)")
        i, j, o = (int(float(m.group(g))) - 1 for g in (1, 2, 3))
        if not (len(terms) == 2 and 0 <= i < len(terms[0]) and 0 <= j < len(terms[1])
                and 0 <= o < len(outs)):
            raise ConfigError(f"{where}: rule {r!r} names a membership that is not declared")
        cons[(i, j)] = outs[o]
    return _assemble(where, terms, cons, es, ds, name)


def import_network(path: str | Path, *, e_scale: float | None = None,
                   de_scale: float | None = None, field: str | None = None) -> FuzzyNetwork:
    """Read an ``.fll`` or ``.fis`` file into a network (scales from its abslab comment).

    ``field`` names the setting the path came from in every error
    (``controller.network.initial = 'net.fis': ...``); without it the file is named.
    """
    p = Path(path)
    name = f"{field or 'network file'} = '{p}'"
    if p.suffix.lower() not in (".fll", ".fis"):
        raise ConfigError(f"{name}: must end in .fll or .fis")
    check_regular_file(p, f"{name}:")
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError(f"{name}: cannot be read ({exc.strerror})") from exc
    read = from_fll if p.suffix.lower() == ".fll" else from_fis
    return read(text, e_scale=e_scale, de_scale=de_scale, where=name if field else str(p))
