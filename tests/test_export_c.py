"""C export: compiled with the system C compiler and driven in lock-step with Python."""

import copy
import subprocess

import numpy as np
import pytest

from abslab.interop.export import export, generate, load_source
from abslab.workflows.scenarios import builtin_dict, get_scenario, run_scenario
from external import executable

CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"]


def compile_export(folder, prefix, frozen=False):
    cc = executable("cc")
    exe = folder / ("demo_frozen" if frozen else "demo")
    src = f"{prefix}_frozen.c" if frozen else f"{prefix}.c"
    cmd = [cc, *CFLAGS, *(["-DFROZEN"] if frozen else []), "-o", str(exe),
           str(folder / "main.c"), str(folder / src), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return exe


def drive(exe, folder, slip_ref, slip):
    data = folder / "measured.txt"
    data.write_text("\n".join(f"{float(a)!r} {float(b)!r}" for a, b in zip(slip_ref, slip,
                                                                            strict=True)))
    out = subprocess.run([str(exe), str(data)], capture_output=True, text=True, check=True,
                         timeout=120)
    return np.array([float(v) for v in out.stdout.split()])


def rel_err(c, py):
    return float(np.max(np.abs(c - py) / np.maximum(np.abs(py), 1e-300)))


def scenario_dict(name, **learning):
    d = copy.deepcopy(builtin_dict(name))
    if learning:
        d["controller"].setdefault("network", {}).setdefault("learning", {}).update(learning)
    return d


@pytest.mark.parametrize(("name", "learning"), [
    ("paper", {}),                                      # the paper's sign law
    ("paper", {"boundary_layer": 0.005}),               # nf_smooth
    ("paper", {"gamma": 50.0, "nu": 0.1}),              # adaptive α
    ("paper", {"variant": "gradient", "eta": 100.0}),   # the gradient comparison
    ("paper", {"variant": "follow"}),
])
def test_the_c_controller_reproduces_every_command_of_a_recorded_run(tmp_path, name, learning):
    d = scenario_dict(name, **learning)
    from abslab.workflows.config import scenario_from_dict

    run = run_scenario(scenario_from_dict(d))
    export(d, "c", tmp_path)
    exe = compile_export(tmp_path, "abslab_paper")
    c = drive(exe, tmp_path, run["slip_ref"], run["slip_meas"])
    assert c.size == run.n_samples > 1000
    # the same double operations in the same order: bit for bit (issue 12 asks 1e-12)
    assert rel_err(c, run["command"]) <= 1e-12
    assert np.array_equal(c, run["command"]), rel_err(c, run["command"])


def test_the_lock_step_check_can_fail(tmp_path):
    # a one-ulp change of one gain is seen
    d = scenario_dict("paper")
    run = run_scenario(get_scenario("paper"))
    d["controller"]["kp"] = float(np.nextafter(d["controller"].get("kp", 1.0), 2.0))
    export(d, "c", tmp_path)
    c = drive(compile_export(tmp_path, "abslab_paper"), tmp_path, run["slip_ref"],
              run["slip_meas"])
    assert not np.array_equal(c, run["command"])


def test_the_frozen_variant_and_the_pid(tmp_path):
    # frozen: the network fixed at the exported θ, as the Python scheme with learning off
    # would be; checked against the Python network with the same θ and no learning
    from abslab.core.controllers.base import Measurement
    from abslab.core.controllers.scheme import NetworkSpec, SlipControlScheme
    from abslab.core.learning import LearningLaw

    run = run_scenario(get_scenario("paper"))
    run.save(tmp_path / "run")
    files = export(tmp_path / "run", "c", tmp_path / "c")
    assert {p.name for p in files} == {"abslab_paper.h", "abslab_paper.c",
                                       "abslab_paper_frozen.h", "abslab_paper_frozen.c",
                                       "main.c"}
    exe = compile_export(tmp_path / "c", "abslab_paper", frozen=True)
    c = drive(exe, tmp_path / "c", run["slip_ref"], run["slip_meas"])
    src = load_source(tmp_path / "run")
    net = src.network
    assert net is not None
    frozen = NetworkSpec(3, 3, law=LearningLaw(alpha=1e-300), theta0=src.theta,
                         freeze_when_saturated=False)
    cfg = src.config
    py = SlipControlScheme(kp=cfg.kp, kd=cfg.kd, k_out=cfg.k_out, k_int=cfg.k_int,
                           derivative_tf=cfg.derivative_tf, network=frozen)
    py.reset(Ts=src.Ts, command_range=(src.u_min, src.u_max))
    ref = np.array([py.step(Measurement(0.0, 1.0, 1.0, float(s), float(r)))
                    for r, s in zip(run["slip_ref"], run["slip_meas"], strict=True)])
    # α = 1e-300 moves θ by at most 1e-303 per step: below every parameter's last bit
    assert rel_err(c, ref) <= 1e-12
    # PID: one variant, also bit for bit with its recorded run
    pid = run_scenario(get_scenario("stop-20-dry-asphalt"))
    files = export("stop-20-dry-asphalt", "c", tmp_path / "pid")
    assert {p.name for p in files} == {"abslab_stop_20_dry_asphalt.h",
                                       "abslab_stop_20_dry_asphalt.c", "main.c"}
    exe = compile_export(tmp_path / "pid", "abslab_stop_20_dry_asphalt")
    c = drive(exe, tmp_path / "pid", pid["slip_ref"], pid["slip_meas"])
    assert np.array_equal(c, pid["command"])
    text = generate(load_source("stop-20-dry-asphalt"))["abslab_stop_20_dry_asphalt.c"]
    assert "ts_output" not in text and "learn(" not in text
    assert "INFINITY" not in text or "U_MAX" in text


def test_the_code_uses_no_heap_and_no_recursion():
    files = generate(load_source("paper"))
    body = files["abslab_paper.c"]
    for banned in ("malloc", "calloc", "realloc", "free(", "alloca", "VLA"):
        assert banned not in body
    # no function calls itself: each defined function's name appears once before its body
    import re

    for name in re.findall(r"^(?:static )?(?:double|void) (\w+)\(", body, flags=re.M):
        start = body.index(f"{name}(")
        end = body.index("\n}\n", start)
        assert f"{name}(" not in body[body.index("{", start):end], name


def test_a_sensor_fault_holds_the_last_command(tmp_path):
    run = run_scenario(get_scenario("paper"))
    export("paper", "c", tmp_path)
    exe = compile_export(tmp_path, "abslab_paper")
    ref, slip = run["slip_ref"][:50].copy(), run["slip_meas"][:50].copy()
    slip[20] = np.nan
    c = drive(exe, tmp_path, ref, slip)
    assert np.isfinite(c).all() and c[20] == c[19]


def has_fma():
    try:
        return " fma " in open("/proc/cpuinfo").read()
    except OSError:
        return False


@pytest.fixture(scope="module")
def paper_run():
    return run_scenario(get_scenario("paper"))


def build_and_drive(tool, flags, folder, run, src=None, name="demo"):
    src = src or folder / "abslab_paper.c"
    exe = folder / name
    res = subprocess.run([tool, *flags, "-o", str(exe), str(folder / "main.c"), str(src), "-lm"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return drive(exe, folder, run["slip_ref"], run["slip_meas"])


@pytest.mark.parametrize("opt", ["-O2", "-O3"])
@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_march_native_stays_bit_exact_under_gcc_and_clang(tmp_path, cc, opt, paper_run):
    # -march=native makes FMA available; GCC in its GNU mode and clang then fuse a*b + c
    # unless the source says not to (issue 21: 1.4e-9 off on the paper run). On an AVX-512
    # machine GCC 12 also miscompiled the old per-field reset loops (issue 32: theta[12] = 1
    # instead of 0, every command off, by up to 34.6 N m).
    from abslab.interop.export.c_code import NO_CONTRACTION

    tool = executable(cc)
    export("paper", "c", tmp_path)
    flags = [opt, "-march=native", "-Wall", "-Wextra", "-Werror"]  # no -std: GNU mode
    assert np.array_equal(build_and_drive(tool, flags, tmp_path, paper_run),
                          paper_run["command"])
    # and the frozen variant of the same export: as built with the portable flags
    frozen = build_and_drive(tool, [*flags, "-DFROZEN"], tmp_path, paper_run,
                             src=tmp_path / "abslab_paper_frozen.c", name="frozen")
    portable = drive(compile_export(tmp_path, "abslab_paper", frozen=True), tmp_path,
                     paper_run["slip_ref"], paper_run["slip_meas"])
    assert frozen.size == paper_run.n_samples and np.array_equal(frozen, portable)
    if has_fma() and opt == "-O3":  # the check can fail: without the pragma the commands differ
        src = tmp_path / "abslab_paper.c"
        text = src.read_text()
        for line in NO_CONTRACTION:
            text = text.replace(line + "\n", "")
        src.write_text(text)
        assert not np.array_equal(build_and_drive(tool, flags, tmp_path, paper_run, name="fused"),
                                  paper_run["command"])


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_the_export_is_clean_under_address_and_undefined_behaviour_sanitizers(tmp_path, cc,
                                                                            paper_run):
    tool = executable(cc)
    export("paper", "c", tmp_path)
    flags = ["-std=c99", "-O1", "-g", "-fsanitize=undefined,address",
             "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-Wall", "-Wextra", "-Werror"]
    # any report ends the program with a non-zero status, so drive() (check=True) fails
    assert np.array_equal(build_and_drive(tool, flags, tmp_path, paper_run), paper_run["command"])


def test_the_reset_is_one_struct_assignment():
    # no loop for a vectoriser to get wrong: the state comes from a static initial state
    for name in ("paper", "stop-20-dry-asphalt"):
        files = generate(load_source(name))
        body = next(text for file, text in files.items() if file.endswith(".c")
                    and file != "main.c")
        start = body.index("_reset(")
        reset = body[body.index("{", start):body.index("\n}\n", start)]
        assert reset.strip("{} \n") == "*s = INITIAL;", reset
        assert "static const" in body[:start] and "INITIAL = {" in body[:start]


def test_a_cpp_host_links_the_c_controller(tmp_path):
    cc, cxx = executable("gcc"), executable("g++")
    export("paper", "c", tmp_path)
    assert 'extern "C" {' in (tmp_path / "abslab_paper.h").read_text()
    (tmp_path / "host.cpp").write_text(
        '#include <cstdio>\n#include "abslab_paper.h"\n'
        "int main() { static abslab_paper_state s; abslab_paper_init(&s);\n"
        '  std::printf("%.17g\\n", abslab_paper_step(&s, 0.2, 0.1)); return 0; }\n')
    obj = tmp_path / "ctrl.o"
    subprocess.run([cc, *CFLAGS, "-c", "-o", str(obj), str(tmp_path / "abslab_paper.c")],
                   check=True, capture_output=True, timeout=120)
    res = subprocess.run([cxx, "-O2", "-Wall", "-Werror", "-o", str(tmp_path / "host"),
                          str(tmp_path / "host.cpp"), str(obj), "-lm"], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    out = subprocess.run([str(tmp_path / "host")], capture_output=True, text=True, check=True)
    assert float(out.stdout) == drive(compile_export(tmp_path, "abslab_paper"), tmp_path,
                                      [0.2], [0.1])[0]
