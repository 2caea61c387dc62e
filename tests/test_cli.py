"""The `jaxgear` command line: `tvms` figures, overrides, error messages, the figure file."""

import json
import math
import os
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from jaxgear._cli._app import app


runner = CliRunner()
KEYS = {
    "mean",
    "min",
    "max",
    "iso_c_prime",
    "iso_c_gamma",
    "eps_alpha",
    "eps_beta",
    "r_b1",
    "r_b2",
    "r_f1",
    "r_f2",
}


def tvms_json(*args):
    result = runner.invoke(app, ["tvms", "--preset", "zhang2025_v0", "--json", *args])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


@pytest.fixture(scope="module")
def preset():
    return tvms_json()


def test_json_keys_and_ranges(preset):
    assert KEYS <= set(preset)
    assert all(isinstance(preset[k], float) for k in KEYS)
    assert 5e8 < preset["mean"] < 7e8
    assert preset["min"] < preset["mean"] < preset["max"]
    assert 0 < preset["peak_to_peak"] < 0.3 * preset["mean"]
    assert 3e8 < preset["single_pair_max"] < 6e8
    # ISO figures are for the face width, in N/m.
    assert 3e8 < preset["iso_c_prime"] < preset["iso_c_gamma"] < 8e8
    assert 1.4 < preset["eps_alpha"] < 1.7
    assert 2.4 < preset["eps_beta"] < 2.7
    # docs/mesh_stiffness.md, geometry: r_b1 = 17.15 mm > r_f1, r_b2 = 53.08 mm < r_f2 (SI: metres).
    assert preset["r_b1"] == pytest.approx(17.15e-3, abs=1e-5)
    assert preset["r_b2"] == pytest.approx(53.08e-3, abs=1e-5)
    assert preset["r_b1"] > preset["r_f1"]
    assert preset["r_b2"] < preset["r_f2"]


def test_set_helix_angle_changes_overlap_ratio(preset):
    changed = tvms_json("--set", "helix_angle=25deg")
    expected = 32e-3 * math.sin(math.radians(25)) / (math.pi * 1.6e-3)
    assert changed["eps_beta"] == pytest.approx(expected, rel=1e-12)
    assert changed["eps_beta"] > preset["eps_beta"]
    assert changed["mean"] != preset["mean"]


def test_normal_direction_is_transverse_over_cos2(preset):
    normal = tvms_json("--direction", "normal")
    beta_b = math.asin(math.sin(math.radians(23.5)) * math.cos(math.radians(19)))
    assert normal["mean"] == pytest.approx(preset["mean"] / math.cos(beta_b) ** 2, rel=1e-12)
    assert normal["iso_c_gamma"] == preset["iso_c_gamma"]


def test_config_file_after_preset(tmp_path):
    path = tmp_path / "wide.toml"
    path.write_text("face_width = 40e-3\n[pinion]\nbore_radius = 8e-3\n")
    result = runner.invoke(app, ["tvms", "-p", "zhang2025_v0", "-c", str(path), "--json"])
    assert result.exit_code == 0, result.output
    wide = json.loads(result.stdout)
    assert wide["eps_beta"] == pytest.approx(2.5385 * 40 / 32, rel=1e-4)


@pytest.mark.parametrize(
    "args, named",
    [
        (["--set", "foo=1"], "foo"),
        (["--set", "pinion.toothcount=21"], "pinion.toothcount"),
        (["--set", "pinion.bore_radius=abc"], "pinion.bore_radius"),
        (["--set", "helix_angle=50deg"], "helix_angle"),
        (["--set", "gear.bore_radius=0.06"], "gear.bore_radius"),
        (["--set", "helix_angle"], "helix_angle"),
        (["--config", "missing.toml"], "missing.toml"),
        (["--preset", "nope"], "nope"),
    ],
)
def test_bad_input_exits_2_naming_it(args, named):
    base = [] if "--preset" in args else ["--preset", "zhang2025_v0"]
    result = runner.invoke(app, ["tvms", *base, *args])
    assert result.exit_code == 2, result.output
    assert named in result.stderr
    assert result.stderr.startswith("error: ")
    assert len(result.stderr.strip().splitlines()) == 1
    assert "Traceback" not in result.output


def test_no_source_exits_2():
    result = runner.invoke(app, ["tvms"])
    assert result.exit_code == 2
    assert "--preset" in result.stderr


def test_bad_config_file_is_named(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("face_width = [\n")
    result = runner.invoke(app, ["tvms", "-c", str(path)])
    assert result.exit_code == 2
    assert "bad.toml" in result.stderr


def test_error_in_a_real_process_has_no_traceback():
    code = "from jaxgear._cli._app import app; app()"
    args = ["tvms", "--preset", "zhang2025_v0", "--set", "pinion.foo=1"]
    done = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2
    assert "pinion.foo" in done.stderr
    assert "Traceback" not in done.stderr
    assert done.stdout == ""


def test_out_writes_png(tmp_path):
    out, parts = tmp_path / "tvms.png", tmp_path / "parts.png"
    args = ["tvms", "-p", "zhang2025_v0", "--periods", "2", "--out", str(out)]
    result = runner.invoke(app, [*args, "--parts", str(parts)])
    assert result.exit_code == 0, result.output
    for path in (out, parts):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert path.stat().st_size > 10_000
    for word in ("mean", "min", "max", "peak-to-peak", "c_gamma", "eps_alpha", "r_f1"):
        assert word in result.stdout


def test_presets_lists_zhang2025():
    result = runner.invoke(app, ["presets"])
    assert result.exit_code == 0
    assert "zhang2025_v0" in result.stdout
    assert "zhang2025\n" in result.stdout or "zhang2025 " in result.stdout


def test_version():
    import importlib.metadata

    import jaxgear as jg

    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0, result.output
    assert result.stdout == f"jaxgear {jg.__version__}\n"
    assert jg.__version__ == importlib.metadata.version("jaxgear")


def test_help_texts_read_as_paragraphs():
    """Each command's help is its docstring with the line breaks inside paragraphs removed,
    so `--help` reflows it: every first paragraph shows whole on one line of a wide
    terminal's command list."""
    commands = {c.callback.__name__: c for c in app.registered_commands}
    assert {
        "tvms",
        "presets",
        "simulate",
        "modes",
        "sweep",
        "plot",
        "optimize",
        "ste",
        "dataset",
        "runup",
    } <= set(commands)
    result = runner.invoke(app, ["--help"], env={"COLUMNS": "200"}, terminal_width=200)
    assert result.exit_code == 0, result.output
    for name, c in commands.items():
        paragraphs = c.help.split("\n\n")
        assert all(p and "\n" not in p for p in paragraphs), (name, c.help)
        first = paragraphs[0]
        assert len(first) < 90, (name, first)
        assert any(name in line and first in line for line in result.stdout.splitlines()), name


def test_the_commands_xla_flags_compute_the_geometry_right():
    """Under the XLA flags the commands set for themselves, a batch of pairs (helix angles,
    `vmap`) has the contact ratios of the pairs one by one: 512-bit vectors once made XLA
    miscompile this (4.07 instead of 1.72)."""
    from jaxgear._cli._options import cpu_xla_flags

    code = (
        "import jax; jax.config.update('jax_enable_x64', True)\n"
        "import equinox as eqx, jax.numpy as jnp, numpy as np, jaxgear as jg\n"
        "pair = jg.gear_pair_from_config(jg.load_config('zhang2025_v0'))\n"
        "helix = jnp.deg2rad(jnp.linspace(5.0, 35.0, 16))\n"
        "ratio = lambda b: eqx.tree_at(lambda p: p.helix_angle, pair, b).geometry().contact_ratio\n"
        "batch = np.asarray(eqx.filter_jit(jax.vmap(ratio))(helix))\n"
        "one = np.asarray([float(ratio(b)) for b in helix])\n"
        "np.testing.assert_allclose(batch, one, rtol=1e-12)\n"
        "print('ok', one.min(), one.max())\n"
    )
    env = {**os.environ, "XLA_FLAGS": cpu_xla_flags("")}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.startswith("ok")


def test_tvms_reports_the_foundation_fit_range():
    """The zhang2025 pinion's theta_f (0.133 rad) lies outside the 0.01-0.12 rad over which
    the fillet-foundation coefficients were fitted: `tvms` says so, in text and JSON."""
    result = runner.invoke(app, ["tvms", "--preset", "zhang2025_v0", "--json"])
    assert result.exit_code == 0, result.output
    fit = json.loads(result.stdout)["foundation_fit"]
    assert fit["range"]["theta_f"] == [0.01, 0.12]
    assert fit["theta_f"][0] > 0.12 and 0.01 < fit["theta_f"][1] < 0.12
    assert len(fit["outside"]) == 1 and fit["outside"][0].startswith("pinion theta_f")
    text = runner.invoke(app, ["tvms", "--preset", "zhang2025_v0"]).stdout
    assert "note: pinion theta_f" in text and "extrapolated" in text


def test_an_abort_is_one_line_and_exit_code_1(monkeypatch, capsys):
    import typer

    import jaxgear._cli._app as cli

    def abort(**kwargs):
        raise typer.Abort()

    monkeypatch.setattr(cli, "app", abort)
    with pytest.raises(SystemExit) as exit_:
        cli.main()
    assert exit_.value.code == 1
    assert capsys.readouterr().err.strip() == "aborted"
