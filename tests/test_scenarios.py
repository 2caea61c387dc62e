"""Scenario files (`examples/zhang2025/*.toml`): a configuration based on a named preset,
with a `[sweep]` table that `jaxgear sweep --config FILE` runs without other arguments. The
figures' scenarios share every input but their held values."""

from pathlib import Path

import pytest
from helpers import fixed_horizon

import jaxgear as jg
from jaxgear._cli._sweep import DirectionChoice, _scenario


ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "examples" / "zhang2025").glob("*.toml"))
HELD = {"speed", "backlash", "error_amplitude", "mesh_damping_ratio", "sweep"}
"""What a figure's scenario may set: the paper's held values (and its swept one)."""


def test_a_scenario_is_its_preset_with_its_own_values(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(
        'preset = "zhang2025_v0"\nbacklash = 2e-5\n'
        '[sweep]\nparameter = "speed"\nstart = 3000\nstop = "5000"\npoints = 3\n'
    )
    cfg = jg.load_config(path=path)
    assert cfg["sweep"] == {"parameter": "speed", "start": 3000.0, "stop": 5000.0, "points": 3}
    base = jg.load_config("zhang2025_v0", overrides=["backlash=2e-5"])
    assert {k: v for k, v in cfg.items() if k != "sweep"} == base
    # the command line's sweep wins over the scenario's, its --points too
    assert _scenario(cfg, None, None, None, None, None) == ("speed", "3000.0", "5000.0", 3, None)
    assert _scenario(cfg, "backlash", "0", "1e-5", None, None) == (
        "backlash",
        "0",
        "1e-5",
        100,
        None,
    )
    assert _scenario(cfg, None, None, None, 7, None)[3] == 7
    down = dict(cfg, sweep={**cfg["sweep"], "direction": "down"})
    assert _scenario(down, None, None, None, None, None)[4] is DirectionChoice.down


@pytest.mark.parametrize(
    "text, message",
    [
        ('[sweep]\nparameter = "speed"\nstart = 1\n', r"\[sweep\] in .*: missing key\(s\) stop"),
        (
            '[sweep]\nparameter = "speed"\nstart = 1\nstop = 2\nlanes = 3\n',
            r"unknown key 'sweep\.lanes'",
        ),
        (
            '[sweep]\nparameter = "speed"\nstart = 1\nstop = 2\npoints = 0\n',
            r"sweep\.points .*: expected a whole number >= 1",
        ),
        (
            '[sweep]\nparameter = "speed"\nstart = 1\nstop = 2\ndirection = "left"\n',
            r"sweep\.direction .*: expected up, down or both",
        ),
        ("preset = 3\n", r"preset .*: expected a preset's name"),
        ('preset = "nope"\n', r"unknown preset 'nope'"),
        ("[bearing]\nk = 1\n", r"unknown table \[bearing\] .*known tables: pinion, gear, sweep"),
    ],
)
def test_bad_scenarios_are_refused(tmp_path, text, message):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        jg.load_config("zhang2025_v0" if "preset" not in text else None, path)


def test_the_sweep_command_needs_a_range_or_a_scenario(tmp_path):
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    out = tmp_path / "s.nc"
    runner = CliRunner()
    for args, message in (
        ([], "give PARAMETER START STOP, or a --config scenario with a [sweep] table"),
        (["speed", "3000"], "PARAMETER START STOP: give all three"),
    ):
        done = runner.invoke(app, ["sweep", *args, "--preset", "zhang2025_v0", "--out", str(out)])
        assert done.exit_code == 2
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0]
    path = tmp_path / "s.toml"
    path.write_text('preset = "zhang2025_v0"\n')
    done = runner.invoke(
        app, ["sweep", "--preset", "zhang2025", "--config", str(path), "--out", str(out)]
    )
    assert done.exit_code == 2 and "is based on preset 'zhang2025_v0'" in done.stderr
    assert not out.exists()


FIGURES = {  # figure -> (its sweep or panel's group: the bifurcation figure it belongs to)
    "fig05": "fig05",
    "fig06": "fig06",
    **{f"fig{n:02d}": "fig07" for n in range(7, 12)},
    **{f"fig{n:02d}": "fig12" for n in range(12, 15)},
    **{f"fig{n:02d}": "fig15" for n in range(15, 20)},
}
"""The paper's Section 4 figures: Figs. 8-11 are the panels of Fig. 7's backlash route,
13-14 of Fig. 12's error route, 16-19 of Fig. 15's damping route."""


def _scenario_config(name):
    return jg.load_config(path=ROOT / "examples" / "zhang2025" / f"{name}.toml")


def test_every_figure_has_a_scenario_that_differs_from_the_preset_in_held_values_only():
    """One scenario per figure of Section 4; each is the zhang2025 preset with the paper's
    held values (speed, backlash, error amplitude, mesh damping ratio) and nothing else
    changed, so the shared inputs (bodies, torque, bearing damping, error phase and
    harmonics) are the same in every scenario."""
    assert [p.stem for p in SCENARIOS] == sorted(FIGURES)
    preset = jg.load_config("zhang2025")
    for name in FIGURES:
        cfg = _scenario_config(name)
        changed = {k for k in cfg.keys() | preset.keys() if cfg.get(k) != preset.get(k)}
        assert changed <= HELD, (name, changed - HELD)


def test_a_routes_panels_hold_what_its_diagram_holds():
    """Figs. 8-11 are points of Fig. 7's backlash sweep, 13-14 of Fig. 12's error sweep,
    16-19 of Fig. 15's damping sweep: each panel's scenario holds its diagram's values
    and sets the swept one within the diagram's range; a diagram has a [sweep] table, a
    panel none."""
    for name, group in FIGURES.items():
        cfg, diagram = _scenario_config(name), _scenario_config(group)
        sweep = diagram["sweep"]
        if name == group:
            continue
        assert "sweep" not in cfg, name
        swept = sweep["parameter"]
        assert sweep["start"] <= cfg[swept] <= sweep["stop"], name
        for key in HELD - {"sweep", swept}:
            assert cfg.get(key) == diagram.get(key), (name, key)


def _labels(ds):
    from jaxgear._sweep._point import MOTION_NAMES

    return [
        f"period-{int(p)}" if MOTION_NAMES[int(m)] == "periodic" else MOTION_NAMES[int(m)]
        for m, p in zip(ds.motion.values, ds.period.values, strict=True)
    ]


def test_the_backlash_route_of_fig07_comes_with_back_flank_impacts():
    """Fig. 7's scenario at the paper's landmark backlashes, by a sweep at the horizon of its
    calibration (300 + 64 mesh periods, 50 for the Lyapunov exponent): period-1 at 10 um,
    chaos at 18 um, period-2 at 30 um and chaos again at 45 um, as the paper has. The chaos
    at 45 um strikes the back flank (`contact_fractions`, counted from the mesh deflection),
    which the preset's own 10 um of error never does: there the backlash cannot act."""
    horizon = dict(transient_periods=300, kept_periods=64, samples_per_period=16)
    model = jg.dynamics_from_config(_scenario_config("fig07"))
    ds = jg.sweep(
        model,
        "backlash",
        [1e-5, 1.8e-5, 3e-5, 4.5e-5],
        lyapunov_periods=50,
        horizon=fixed_horizon(**horizon),
    )
    assert _labels(ds) == ["period-1", "chaotic", "period-2", "chaotic"]
    import equinox as eqx
    import jax.numpy as jnp

    def back(m):
        m = eqx.tree_at(lambda m: m.backlash, m, jnp.asarray(4.5e-5))
        return jg.contact_fractions(jg.simulate(m, **horizon)).back

    assert back(model) > 0.01
    assert back(jg.dynamics_from_config(jg.load_config("zhang2025"))) == 0.0
