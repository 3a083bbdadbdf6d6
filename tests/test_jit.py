"""Compiled right-hand sides (bearingcert.simulation.jit): same bits, cache, policy, failures."""

from __future__ import annotations

import json
import os
import stat
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from bearingcert.cli.app import app
from bearingcert.errors import ArgumentError, NumericalApproximationWarning
from bearingcert.simulation import Simulator, simulate
from bearingcert.simulation import jit
from bearingcert.simulation.integrate import VM_EVALUATION
from bearingcert.model import formation_from_dict, load_formation, shipped_formations
from conftest import make_spec

pytestmark = pytest.mark.skipif(jit.c_compiler() is None, reason="no C compiler")

SMALL = [n for n in shipped_formations()
         if (lambda f: f.n * f.dimension < jit.JIT_MAX_STATES)(load_formation(n))]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache folder and a fresh in-process run count."""
    monkeypatch.setenv("BEARINGCERT_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(jit, "_SPENT", {})
    monkeypatch.setattr(jit, "_FAILED", {})
    monkeypatch.setattr(jit, "_LOADED", {})
    return tmp_path


@pytest.fixture
def compiles(monkeypatch):
    """Count the compilations (they still happen)."""
    calls = []
    real = jit.compile_ode

    def counting(fn, key=None):
        calls.append(key)
        return real(fn, key)

    monkeypatch.setattr(jit, "compile_ode", counting)
    return calls


def _libraries(folder):
    return sorted(p.name for p in folder.rglob("*.so"))


@pytest.mark.parametrize("law", ["compensated", "plain"])
@pytest.mark.parametrize("name", SMALL)
def test_compiled_is_bit_identical(name, law, cache):
    # the promise of the module: the C does the virtual machine's operations in its order
    f = load_formation(name)
    horizon = min(f.simulation.horizon, 10.0)
    vm = simulate(f, horizon=horizon, law=law, jit="never")
    cc = simulate(f, horizon=horizon, law=law, jit="always")
    assert vm.stats.evaluation == VM_EVALUATION
    assert cc.stats.evaluation.startswith("compiled C")
    assert np.array_equal(vm.t, cc.t)
    assert np.array_equal(vm.x, cc.x)
    assert np.array_equal(vm.step_scale, cc.step_scale)
    assert (vm.stats.steps, vm.stats.rhs_evaluations, vm.stats.jacobian_evaluations) == (
        cc.stats.steps, cc.stats.rhs_evaluations, cc.stats.jacobian_evaluations)


def test_compiled_is_bit_identical_idas_and_moving_leaders(cache):
    f = load_formation("paper-case2")  # moving leaders: the start time enters the ode
    for integrator in ("idas", "cvodes"):
        vm = simulate(f, horizon=8, integrator=integrator, jit="never")
        cc = simulate(f, horizon=8, integrator=integrator, jit="always")
        assert cc.stats.evaluation.startswith("compiled C")
        assert np.array_equal(vm.x, cc.x)


def test_chunks_reuse_the_library(cache, compiles):
    f = load_formation("square")
    whole = simulate(f, horizon=6, jit="never")
    sim = Simulator(f, horizon=6, jit="always")
    pieces = sim.run(chunks=5)
    assert len(compiles) == 1
    assert pieces.stats.evaluation.startswith("compiled C")
    # chunks restart the BDF method: not the same steps as one call, the same as VM chunks
    vm_pieces = Simulator(f, horizon=6, jit="never").run(chunks=5)
    assert np.array_equal(pieces.x, vm_pieces.x)
    assert abs(pieces.final_error - whole.final_error) < 1e-6


def test_cache_hit_does_not_compile(cache, compiles):
    f = load_formation("square")
    a = simulate(f, horizon=5, jit="always")
    assert len(compiles) == 1 and len(_libraries(cache)) == 1
    jit._SPENT.clear()
    jit._LOADED.clear()  # as a new process
    b = simulate(f, horizon=5, jit="auto")  # first run of the process: the cache holds it
    c = simulate(f, horizon=5, jit="always")
    assert len(compiles) == 1
    assert b.stats.evaluation.startswith("compiled C") and np.array_equal(a.x, b.x)
    assert np.array_equal(a.x, c.x)


def test_auto_compiles_at_break_even(cache, compiles, monkeypatch):
    # ski rental: compile before the first run after 0.05 s were spent in the VM
    monkeypatch.setattr(jit, "JIT_BREAK_EVEN_S", 0.05)
    f = load_formation("square")
    sim = Simulator(f, horizon=5)  # jit = "auto", the default
    assert sim.settings.jit == "auto"
    runs = []
    while not compiles:
        runs.append(sim.run())
        assert len(runs) < 500
    vm = [r.stats.wall_time_s for r in runs[:-1]]
    assert {r.stats.evaluation for r in runs[:-1]} == {VM_EVALUATION}
    assert runs[-1].stats.evaluation.startswith("compiled C")
    assert sum(vm[:-1]) < 0.05 <= sum(vm)
    assert all(np.array_equal(runs[0].x, r.x) for r in runs)
    # the compile time is in the build time of the run that compiled
    assert runs[-1].stats.build_time_s > runs[0].stats.build_time_s
    third = Simulator(f, horizon=5).run()  # a new simulator: from the cache, no compile
    assert len(compiles) == 1 and third.stats.evaluation.startswith("compiled C")


def test_auto_single_runs_do_not_compile(cache, compiles):
    f = load_formation("square")
    for _ in range(3):  # a few short runs: far from the break-even time
        simulate(f, horizon=5)
    assert compiles == [] and _libraries(cache) == []


def test_never_stays_in_the_virtual_machine(cache, compiles):
    f = load_formation("square")
    sim = Simulator(f, horizon=5, jit="never")
    runs = [sim.run() for _ in range(3)]
    assert compiles == [] and _libraries(cache) == []
    assert {r.stats.evaluation for r in runs} == {VM_EVALUATION}


def test_key_follows_the_closed_loop(cache):
    f1 = load_formation("paper-case1")  # psi != 0: b and eps are in the ode
    simulate(f1, horizon=2, jit="always")
    simulate(f1, horizon=3, points=31, jit="always")  # horizon and grid: the same ode
    assert len(_libraries(cache)) == 1
    simulate(f1, horizon=2, regularization=1e-4, jit="always")  # another eps
    simulate(f1, horizon=2, law="plain", jit="always")  # another law
    f2 = formation_from_dict(make_spec(gains={"a": 12, "b": 1}))
    simulate(f2, horizon=2, jit="always")
    assert len(_libraries(cache)) == 4
    # the gains are inputs of the compiled function (runtime parameters), not in the key
    simulate(formation_from_dict(make_spec()), horizon=2, jit="always")  # a = 10
    other = formation_from_dict({**f1.spec.model_dump(), "gains": {"a": 3.0, "b": 0.5}})
    simulate(other, horizon=2, jit="always")  # paper-case1's b is in its ode: an input too
    assert len(_libraries(cache)) == 4
    # no psi in the square: b and eps drop out of its ode, so they share one library
    simulate(formation_from_dict(make_spec(gains={"a": 10, "b": 3})), horizon=2,
             regularization=1e-3, jit="always")
    assert len(_libraries(cache)) == 4


def test_corrupt_library_is_rebuilt(cache, compiles):
    f = load_formation("square")
    ref = simulate(f, horizon=5, jit="never")
    simulate(f, horizon=5, jit="always")
    (lib,) = list(cache.rglob("*.so"))
    lib.unlink()  # a new file, not the loaded one overwritten in place (that one is mapped)
    lib.write_bytes(b"\x7fELF truncated")
    jit._SPENT.clear()
    jit._LOADED.clear()
    again = simulate(f, horizon=5, jit="auto")  # refused (its SHA-256): deleted, the VM
    assert again.stats.evaluation.startswith(f"{VM_EVALUATION} (cached library refused")
    assert "SHA-256" in again.stats.evaluation and not lib.exists()
    rebuilt = simulate(f, horizon=5, jit="always")
    assert len(compiles) == 2 and lib.exists()
    assert np.array_equal(ref.x, rebuilt.x) and np.array_equal(ref.x, again.x)


def test_no_compiler(cache, monkeypatch):
    monkeypatch.setattr(jit, "c_compiler", lambda: None)
    monkeypatch.setattr(jit, "JIT_BREAK_EVEN_S", 0.0)
    f = load_formation("square")
    sim = Simulator(f, horizon=3)
    sim.run()
    second = sim.run()  # auto: would compile now; there is nothing to compile with
    assert second.stats.evaluation == f"{VM_EVALUATION} (no C compiler for jit = 'auto')"


def test_no_compiler_error(cache, monkeypatch):
    monkeypatch.setattr(jit, "c_compiler", lambda: None)
    with pytest.raises(ArgumentError, match="'jit' = 'always' needs a C compiler"):
        simulate(load_formation("square"), horizon=3, jit="always")


def test_compiler_failure_error(cache, monkeypatch, tmp_path_factory):
    bad = tmp_path_factory.mktemp("bin") / "cc"
    bad.write_text("#!/bin/sh\necho 'cc: fatal error: no space left' >&2\nexit 1\n")
    bad.chmod(bad.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("CC", str(bad))
    f = load_formation("square")
    with pytest.raises(ArgumentError, match="failed on the closed loop's code: cc: fatal error"):
        simulate(f, horizon=3, jit="always")
    assert _libraries(cache) == []  # nothing half-written
    assert [p for p in cache.rglob("*") if p.is_file()] == []
    monkeypatch.setattr(jit, "JIT_BREAK_EVEN_S", 0.0)
    calls = []
    real = jit.compile_ode
    monkeypatch.setattr(jit, "compile_ode", lambda fn, key=None: calls.append(1) or real(fn, key))
    jit._FAILED.clear()
    sim = Simulator(f, horizon=3)
    sim.run()
    second = sim.run()  # auto: falls back and says why
    assert second.stats.evaluation.startswith(f"{VM_EVALUATION} (compiling failed: ")
    again = Simulator(f, horizon=3).run()  # a new simulator: the compiler is not run again
    assert calls == [1] and again.stats.evaluation.startswith(f"{VM_EVALUATION} (not compiled: ")


def test_unwritable_cache_error(cache, monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("BEARINGCERT_CACHE_DIR", str(blocker))
    with pytest.raises(ArgumentError, match="cannot write the compiled-code cache"):
        simulate(load_formation("square"), horizon=3, jit="always")


def test_large_formations_are_not_compiled(cache, compiles):
    from bearingcert.design.generators import generate_spec

    f = formation_from_dict(generate_spec("grid", 200, 2, seed=0, perturbation=0.1))
    assert f.n * f.dimension == jit.JIT_MAX_STATES
    traj = simulate(f, horizon=0.01, points=2, integrator="casadi-cvodes", jit="always")
    assert compiles == [] and traj.stats.evaluation == VM_EVALUATION


def test_fixed_step_and_gmres_are_not_compiled(cache, compiles):
    f = load_formation("square")
    for kw in ({"integrator": "rk", "step_size": 1e-3}, {"newton": "gmres"}):
        with warnings.catch_warnings():  # rk's own accuracy warning is not the point here
            warnings.simplefilter("ignore", NumericalApproximationWarning)
            traj = simulate(f, horizon=0.05, points=6, jit="always", **kw)
        assert traj.stats.evaluation == VM_EVALUATION
    assert compiles == []


def test_jit_setting_error():
    with pytest.raises(ArgumentError, match="simulation setting 'jit'"):
        simulate(load_formation("square"), horizon=1, jit="sometimes")


def test_certificate_leaves_out_the_engine(cache):
    from bearingcert.certificate import certify

    f = load_formation("square")
    cert = certify(f, jit="always")
    assert cert.simulation.stats.evaluation.startswith("compiled C")
    text = json.dumps(cert.to_dict(timings=False))  # as in certificate.json
    assert '"evaluation"' not in text and "virtual machine" not in text


def test_cli_jit(cache, tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["simulate", "square", "--horizon", "3", "--jit", "always",
                              "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["evaluation"].startswith("compiled C")
    assert len(_libraries(cache)) == 1
    bad = runner.invoke(app, ["simulate", "square", "--jit", "sometimes"])
    assert bad.exit_code == 2
    assert "jit" in bad.output and "Traceback" not in bad.output
    assert len(bad.output.strip().splitlines()) == 1


def test_cache_dir_env(monkeypatch, tmp_path):
    monkeypatch.setenv("BEARINGCERT_CACHE_DIR", str(tmp_path / "c"))
    assert jit.jit_cache_dir().parent == tmp_path / "c"
    monkeypatch.delenv("BEARINGCERT_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert jit.jit_cache_dir().parent == tmp_path / "x" / "bearingcert"
    assert os.path.basename(jit.jit_cache_dir()).startswith("casadi-")


ALL_OPS = ("0.01*(sin(x1) + cos(x2) + tan(0.1*x1) + asin(0.1*tanh(x2)) + acos(0.1*tanh(x1))"
           " + atan(x1) + atan2(x2, 2 + x1**2) + sinh(0.1*x1)/cosh(x2) + exp(-x2**2)"
           " + log(2 + x1**2) + abs(x2) + sign(x1) + min(x1, x2, 0.3) + max(x1, 0.5)"
           " + sqrt(1 + x2**2) + (1 + x1**2)**0.75 + x2**3/(1 + x2**4) + 1/(2 + t))")


def test_compiled_is_bit_identical_every_function(cache):
    # every elementary function a spec may use (symbolic.backends.CASADI_OPS), in one psi
    f = formation_from_dict(make_spec(dynamics={"default": [ALL_OPS, f"-{ALL_OPS}"]},
                                      bound="1"))
    vm = simulate(f, horizon=4, jit="never")
    cc = simulate(f, horizon=4, jit="always")
    assert cc.stats.evaluation.startswith("compiled C")
    assert vm.stats.steps > 100
    assert np.array_equal(vm.x, cc.x)


def test_concurrent_compiles_of_one_closed_loop(cache):
    # two processes missing the cache at once: each writes its own temporary file and
    # renames it; the library is whole and loads
    import threading

    import casadi as ca

    f = load_formation("paper-case1")
    d = Simulator(f, horizon=1, jit="never")._runner.dae

    fn = ca.Function("ode", [d["t"], d["x"], d["p"]], [d["ode"]], ["t", "x", "p"], ["ode"])
    key = jit.ode_key(fn)
    errors = []

    def go():
        try:
            jit.compile_ode(fn, key)
        except Exception as exc:  # noqa: BLE001 - collected for the assertion
            errors.append(exc)

    threads = [threading.Thread(target=go) for _ in range(3)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert errors == []
    # the builds agree to the bit (a fixed source name), so the library matches its digest
    assert sorted(p.name for p in cache.rglob("*") if p.is_file()) == [
        f"ode_{key}.so", f"ode_{key}.so.sha256"]
    assert jit.library_problem(jit.jit_cache_dir() / f"ode_{key}.so") is None
    assert jit.load_ode(fn, key) is not None


def test_cache_info_and_clear(cache):
    runner = CliRunner()
    simulate(load_formation("square"), horizon=2, jit="always")
    simulate(load_formation("paper-case1"), horizon=2, jit="always")
    other = cache / "casadi-0.0-old-machine"
    other.mkdir()
    (other / "ode_x.so").write_bytes(b"old")
    info = json.loads(runner.invoke(app, ["cache", "--json"]).stdout)
    assert info["libraries"] == 2 and info["bytes"] == sum(
        p.stat().st_size for p in jit.jit_cache_dir().glob("*.so"))
    assert info["other_versions"] == [str(other)]
    out = runner.invoke(app, ["cache", "--clear"])
    assert out.exit_code == 0 and "removed 4 file(s)" in out.stdout  # 2 libraries, 2 digests
    assert jit.cache_info()["libraries"] == 0 and (other / "ode_x.so").exists()
    assert json.loads(runner.invoke(app, ["cache", "--clear", "--all-versions", "--json"]
                                    ).stdout)["removed"] == 1
    assert not other.exists()
    # after a clear, the next run in the virtual machine gives the same numbers again
    again = simulate(load_formation("square"), horizon=2, jit="auto")
    assert again.stats.evaluation == VM_EVALUATION


def test_compiler_that_cannot_run_error(cache, monkeypatch, tmp_path_factory):
    bad = tmp_path_factory.mktemp("bin") / "cc"
    bad.write_bytes(b"\x00\x01not a program")
    bad.chmod(bad.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("CC", str(bad))
    with pytest.raises(ArgumentError, match="could not be run"):
        simulate(load_formation("square"), horizon=1, jit="always")
    assert [p for p in cache.rglob("*") if p.is_file()] == []


def test_library_that_does_not_load_error(cache, monkeypatch):
    # compiled, but dlopen refuses it (as on a noexec file system): said, not hidden
    import casadi as ca

    def refuse(name, path):
        raise RuntimeError(f"{path}: failed to map segment from shared object")

    monkeypatch.setattr(ca, "external", refuse)
    f = load_formation("square")
    with pytest.raises(ArgumentError, match="does not load from .*noexec"):
        simulate(f, horizon=1, jit="always")
    monkeypatch.setattr(jit, "JIT_BREAK_EVEN_S", 0.0)
    jit._FAILED.clear()
    traj = simulate(f, horizon=1)
    assert traj.stats.evaluation.startswith(f"{VM_EVALUATION} (the compiled library does not")
    again = simulate(f, horizon=1)  # not compiled again in this process
    assert again.stats.evaluation.startswith(f"{VM_EVALUATION} (not compiled: the compiled")


def test_certificate_is_the_same_compiled(cache):
    # the whole certificate (proof, simulation, corroboration, comparison runs) under the
    # compiled right-hand side equals the virtual machine's, but for the setting itself
    from bearingcert.certificate import certify

    f = load_formation("paper-case2")  # moving leaders, an empirical verdict
    a = certify(f, jit="never").to_dict(timings=False)
    b = certify(f, jit="always").to_dict(timings=False)
    for d in (a, b):
        d["settings"]["simulation"].pop("jit")
        d["simulation"]["settings"].pop("jit")
    assert a == b


# --------------------------------------------------------------------------- trust (issue 18)


def _tamper(lib, how):
    if how == "bytes":  # a new file with one byte changed (the loaded one stays mapped)
        data = bytearray(lib.read_bytes())
        data[len(data) // 2] ^= 0xFF
        lib.unlink()
        lib.write_bytes(bytes(data))
        lib.chmod(0o755)
    elif how in ("g+w", "o+w"):
        lib.chmod(lib.stat().st_mode | (stat.S_IWGRP if how == "g+w" else stat.S_IWOTH))
    elif how == "no digest":
        jit.digest_path(lib).unlink()
    elif how == "digest o+w":
        digest = jit.digest_path(lib)
        digest.chmod(digest.stat().st_mode | stat.S_IWOTH)


@pytest.mark.parametrize("how, why", [
    ("bytes", "does not match the SHA-256 recorded"),
    ("g+w", "is writable by group (mode 0775)"),
    ("o+w", "is writable by others (mode 0757)"),
    ("no digest", "has no SHA-256 file beside it"),
    ("digest o+w", "its SHA-256 file ode_"),
])
def test_untrusted_library_is_refused_and_rebuilt(cache, compiles, how, why):
    f = load_formation("square")
    ref = simulate(f, horizon=2, jit="never")
    simulate(f, horizon=2, jit="always")
    (lib,) = list(cache.rglob("*.so"))
    assert stat.S_IMODE(lib.stat().st_mode) & 0o022 == 0
    assert jit.library_problem(lib) is None
    _tamper(lib, how)
    assert why in jit.library_problem(lib)
    jit._SPENT.clear()
    jit._LOADED.clear()  # as a new process
    auto = simulate(f, horizon=2, jit="auto")  # refused: deleted, the virtual machine, why
    assert auto.stats.evaluation.startswith(f"{VM_EVALUATION} (cached library refused")
    assert why in auto.stats.evaluation
    assert not lib.exists() and not jit.digest_path(lib).exists()
    assert np.array_equal(ref.x, auto.x)
    fresh = simulate(f, horizon=2, jit="always")  # a miss now: compiled afresh
    assert fresh.stats.evaluation.startswith("compiled C") and len(compiles) == 2
    assert np.array_equal(ref.x, fresh.x) and jit.library_problem(lib) is None
    # under always a refused library is rebuilt at once, and the evaluation says why
    _tamper(lib, how)
    jit._LOADED.clear()
    rebuilt = simulate(f, horizon=2, jit="always")
    assert rebuilt.stats.evaluation.startswith("compiled C") and len(compiles) == 3
    assert "rebuilt: cached library refused and deleted" in rebuilt.stats.evaluation
    assert why in rebuilt.stats.evaluation
    assert np.array_equal(ref.x, rebuilt.x) and jit.library_problem(lib) is None


def test_symlinked_library_is_refused(cache, tmp_path_factory):
    f = load_formation("square")
    simulate(f, horizon=1, jit="always")
    (lib,) = list(cache.rglob("*.so"))
    elsewhere = tmp_path_factory.mktemp("other") / "lib.so"
    elsewhere.write_bytes(lib.read_bytes())
    lib.unlink()
    lib.symlink_to(elsewhere)
    assert "is not a regular file" in jit.library_problem(lib)


def test_cache_folders_are_created_private(cache):
    root = cache / "fresh"
    os.environ["BEARINGCERT_CACHE_DIR"] = str(root)  # restored by the fixture's monkeypatch
    simulate(load_formation("square"), horizon=1, jit="always")
    folder = jit.jit_cache_dir()
    assert stat.S_IMODE(root.stat().st_mode) == 0o700
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    digest = jit.digest_path(next(folder.glob("*.so")))
    assert stat.S_IMODE(digest.stat().st_mode) == 0o600
    info = jit.cache_info()
    assert info["trusted"] and info["mode"] == "0700" and info["owner"] == os.geteuid()


@pytest.mark.parametrize("which", ["folder", "root"])
def test_world_writable_cache_folder_is_not_used(cache, compiles, which):
    f = load_formation("square")
    ref = simulate(f, horizon=2, jit="never")
    simulate(f, horizon=2, jit="always")
    folder = jit.jit_cache_dir()
    target = folder if which == "folder" else folder.parent
    target.chmod(0o777)
    try:
        problem = jit.cache_problem()
        assert problem == (f"the cache {which} {target} is writable by group and others "
                           "(mode 0777)")
        jit._SPENT.clear()
        jit._LOADED.clear()
        auto = simulate(f, horizon=2, jit="auto")
        assert auto.stats.evaluation == (f"{VM_EVALUATION} (the compiled-code cache is not "
                                         f"used: {problem})")
        assert np.array_equal(ref.x, auto.x) and len(compiles) == 1
        with pytest.raises(ArgumentError, match="'jit' = 'always': the compiled-code cache is "
                                                "not used: .*mode 0777"):
            simulate(f, horizon=2, jit="always")
        res = CliRunner().invoke(app, ["cache"])
        assert res.exit_code == 0 and "NOT USED" in res.stdout and "0777" in res.stdout
        assert json.loads(CliRunner().invoke(app, ["cache", "--json"]).stdout)["trusted"] is False
        if which == "root":  # a world-writable root with the sticky bit (as /tmp) is fine
            target.chmod(0o1777)
            assert jit.cache_problem() is None
            again = simulate(f, horizon=2, jit="auto")
            assert again.stats.evaluation.startswith("compiled C")
            assert np.array_equal(ref.x, again.x)
    finally:
        target.chmod(0o700)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0,
                    reason="needs root to give a folder to another user")
def test_cache_folder_of_another_user_is_not_used(cache):
    f = load_formation("square")
    ref = simulate(f, horizon=1, jit="never")
    simulate(f, horizon=1, jit="always")
    folder = jit.jit_cache_dir()
    (lib,) = list(folder.glob("*.so"))
    os.chown(lib, 4242, -1)
    assert "owned by another user (uid 4242" in jit.library_problem(lib)
    os.chown(folder, 4242, -1)
    assert "owned by another user (uid 4242" in jit.cache_problem()
    jit._LOADED.clear()
    auto = simulate(f, horizon=1, jit="auto")
    assert "the compiled-code cache is not used: the cache folder" in auto.stats.evaluation
    assert np.array_equal(ref.x, auto.x)
    os.chown(folder, 0, -1)
