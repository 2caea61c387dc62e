"""Gear bodies: the teeth's section against quadrature, the analytic limits of the webbed
body, the mass constraint, the derivatives, the inertia range against a brute-force grid,
the refusals and the configuration keys."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import zhang_pair
from scipy.integrate import quad

import jaxgear as jg


RHO = jg.STEEL_DENSITY


@pytest.fixture(scope="module")
def pair():
    return zhang_pair()


def _with_mass(pair, which, mass):
    return eqx.tree_at(lambda p: getattr(p, which).mass, pair, mass)


def _with_bore(pair, which, bore):
    return eqx.tree_at(lambda p: getattr(p, which).bore_radius, pair, bore)


def _annulus(inner, outer, width):
    """Mass and polar inertia of a plain steel annulus, by hand: m (r_o^2 + r_i^2) / 2."""
    mass = RHO * math.pi * width * (outer**2 - inner**2)
    return mass, mass * (outer**2 + inner**2) / 2


@pytest.mark.parametrize("which", ["pinion", "gear"])
def test_teeth_section_against_adaptive_quadrature(pair, which):
    """The teeth: z times the angle a tooth subtends at radius r, integrated over r by SciPy
    (the constant-thickness part below the base circle, then the involute, whose half
    angle is alpha_2 - inv(acos(r_b / r)))."""
    gg = getattr(pair.geometry(), which)
    z = getattr(pair, which).teeth
    r_b, r_f, r_a, a2 = (
        float(getattr(gg, k))
        for k in ("base_radius", "root_radius", "tip_radius", "base_half_angle")
    )

    def angle(r):
        if r < r_b:
            return 2 * math.asin(r_b * math.sin(a2) / r)
        alpha = math.acos(r_b / r)
        return 2 * (a2 - (math.tan(alpha) - alpha))

    split = [max(r_b, r_f)] if r_f < r_b else []
    opts = dict(epsabs=0, epsrel=1e-13, limit=200, points=split or None)
    area = z * quad(lambda r: angle(r) * r, r_f, r_a, **opts)[0]
    polar = z * quad(lambda r: angle(r) * r**3, r_f, r_a, **opts)[0]
    teeth = jg.gear_teeth(pair, which)
    assert float(teeth.teeth_area) == pytest.approx(area, rel=1e-10)
    assert float(teeth.teeth_polar_moment) == pytest.approx(polar, rel=1e-10)
    # standard teeth fill about half of the ring between root and tip circles
    assert 0.45 < area / (math.pi * (r_a**2 - r_f**2)) < 0.55
    assert float(teeth.tooth_height) == pytest.approx(2.25 * 1.6e-3, rel=1e-12)


def test_web_as_thick_as_the_face_is_a_solid_annulus(pair):
    """The mass of a solid blank: the web fills the face width and the body is the plain
    annulus from bore to root circle, I = m (r_o^2 + r_i^2) / 2, plus the teeth."""
    teeth = jg.gear_teeth(pair, "gear")
    b, r_f, r_i = float(teeth.face_width), float(teeth.root_radius), 0.02
    teeth_mass, teeth_inertia = (
        RHO * b * float(teeth.teeth_area),
        RHO * b * float(teeth.teeth_polar_moment),
    )
    m, inertia = _annulus(r_i, r_f, b)
    blank = jg.gear_blank(_with_mass(pair, "gear", m + teeth_mass), "gear")
    assert float(blank.web_thickness) == pytest.approx(b, rel=1e-12)
    assert float(blank.inertia) == pytest.approx(inertia + teeth_inertia, rel=1e-12)


def test_zero_web_is_rim_and_hub(pair):
    """The mass of the teeth, rim and hub alone: no web, I the two annuli's plus the teeth's."""
    body = jg.WebbedBody()
    teeth = jg.gear_teeth(pair, "gear")
    b, r_f, r_i, h_t = (
        float(v) for v in (teeth.face_width, teeth.root_radius, 0.02, teeth.tooth_height)
    )
    rim_mass, rim_inertia = _annulus(r_f - 1.2 * h_t, r_f, b)
    hub_mass, hub_inertia = _annulus(r_i, 1.8 * r_i, b)
    teeth_mass, teeth_inertia = (
        RHO * b * float(teeth.teeth_area),
        RHO * b * float(teeth.teeth_polar_moment),
    )
    mass = rim_mass + hub_mass + teeth_mass
    blank = jg.gear_blank(_with_mass(pair, "gear", mass), "gear", body=body)
    assert abs(float(blank.web_thickness)) < 1e-14
    assert float(blank.inertia) == pytest.approx(
        rim_inertia + hub_inertia + teeth_inertia, rel=1e-12
    )
    assert float(blank.parts()["web"][0]) == pytest.approx(0.0, abs=1e-13)


@pytest.mark.parametrize("mass", [1.3, 1.45, 1.8, 2.2])
def test_webbed_gear_meets_the_mass(pair, mass):
    blank = jg.gear_blank(_with_mass(pair, "gear", mass), "gear")
    assert float(blank.mass) == pytest.approx(mass, rel=1e-12)
    assert 0 < float(blank.web_thickness) < 32e-3
    assert float(blank.rim_inner_radius) > float(blank.hub_radius) > float(blank.bore_radius)


SEAT = 10.5e-3  # a pinion seat that carries 0.92 kg on a shaft of at most 250 mm


@pytest.mark.parametrize(
    "mass, rules",
    [(0.92, {}), (0.8, {"shaft_length": 0.15}), (0.9, {"shaft_ratio": 0.9, "shaft_length": 0.25})],
)
def test_shaft_pinion_by_hand(pair, mass, rules):
    """The shaft body against its parts written out by hand: the solid blank from the axis
    (seat) to the root circle over the face width, journals of the rest of the shaft's
    length, and a coupling annulus whose width makes the mass."""
    body = jg.ShaftBody(**rules)
    teeth = jg.gear_teeth(pair, "pinion")
    blank = body.blank(teeth, mass, SEAT)
    b, r_f = float(teeth.face_width), float(teeth.root_radius)
    r_s = float(body.shaft_ratio) * SEAT
    length, k = float(body.shaft_length), float(body.coupling_ratio)
    teeth_mass = RHO * b * float(teeth.teeth_area)
    teeth_inertia = RHO * b * float(teeth.teeth_polar_moment)
    solid = _annulus(0.0, r_f, b)
    journals = _annulus(0.0, r_s, length - b)
    coupling_mass = mass - teeth_mass - solid[0] - journals[0]
    width = coupling_mass / (RHO * math.pi * ((k * r_s) ** 2 - r_s**2))
    coupling = _annulus(r_s, k * r_s, width)
    assert float(blank.coupling_width) == pytest.approx(width, rel=1e-12)
    assert float(blank.mass) == pytest.approx(mass, rel=1e-12)
    inertia = teeth_inertia + solid[1] + journals[1] + coupling[1]
    assert float(blank.inertia) == pytest.approx(inertia, rel=1e-12)
    dims = blank.dimensions()
    assert dims["shaft length"] == pytest.approx(1e3 * length, rel=1e-12)
    assert dims["coupling width"] == pytest.approx(1e3 * width, rel=1e-12)
    # a part a designer could draw: the coupling no wider than it is round
    assert 0 < width < min(length - b, 2 * k * r_s)
    assert "coupling" in blank.describe() and "polar inertia" in blank.describe()


def test_zhang2025_inertias(pair):
    """The figures of docs/model.md: the webbed gear and the pinion cut on its shaft,
    default rules (a 10.5 mm seat for the pinion), against the 0.65-of-a-disc values
    1.0035e-4 and 1.5152e-3 kg m^2 of the zhang2025_v0 preset."""
    gear = jg.gear_blank(pair, "gear")
    pinion = jg.gear_blank(_with_bore(pair, "pinion", SEAT), "pinion", body=jg.ShaftBody())
    # regression pins: jaxgear's own output when docs/model.md was written (the mass and
    # inertia rules themselves are checked against closed forms above)
    assert float(gear.inertia) == pytest.approx(2.5339e-3, rel=1e-4)
    assert float(gear.web_thickness) == pytest.approx(7.16e-3, rel=1e-3)
    assert float(pinion.inertia) == pytest.approx(1.2523e-4, rel=1e-4)
    assert float(pinion.coupling_width) == pytest.approx(24.89e-3, rel=1e-3)
    # a webbed gear of a given mass has more inertia than a solid disc of that mass
    disc = 0.5 * 1.45 * float(pair.geometry().gear.pitch_radius) ** 2
    assert float(gear.inertia) > disc > 1.5152e-3


def test_inertia_derivatives(pair):
    """d I / d mass against central differences and the closed form: the extra mass goes
    into the web, whose mean square radius is (r_rim^2 + r_hub^2) / 2 (for the shaft,
    r_s^2 / 2); d I / d bore against central differences."""

    def inertia(mass, bore, which="gear", body=None):
        p = _with_bore(_with_mass(pair, which, mass), which, bore)
        return jg.body_inertia(p, which, body=body)

    d_mass, d_bore = jax.grad(inertia, (0, 1))(jnp.asarray(1.45), jnp.asarray(0.02))
    h = 1e-4
    fd = (inertia(1.45 + h, 0.02) - inertia(1.45 - h, 0.02)) / (2 * h)
    assert float(d_mass) == pytest.approx(float(fd), rel=1e-9)
    blank = jg.gear_blank(pair, "gear")
    web_radius2 = (float(blank.rim_inner_radius) ** 2 + float(blank.hub_radius) ** 2) / 2
    assert float(d_mass) == pytest.approx(web_radius2, rel=1e-12)
    h = 1e-6
    fd = (inertia(1.45, 0.02 + h) - inertia(1.45, 0.02 - h)) / (2 * h)
    assert float(d_bore) == pytest.approx(float(fd), rel=1e-6)
    # the pinion's extra mass goes into the coupling: (r_c^2 + r_s^2) / 2
    shaft = jg.ShaftBody(shaft_ratio=0.9)
    d_mass = jax.grad(inertia)(jnp.asarray(0.92), jnp.asarray(SEAT), "pinion", shaft)
    r_s = 0.9 * SEAT
    assert float(d_mass) == pytest.approx(((2 * r_s) ** 2 + r_s**2) / 2, rel=1e-12)


def test_jit_and_vmap_equal_eager(pair):
    masses = jnp.linspace(1.3, 1.8, 4)
    eager = [float(jg.body_inertia(_with_mass(pair, "gear", m), "gear")) for m in masses]
    batched = jax.jit(jax.vmap(lambda m: jg.body_inertia(_with_mass(pair, "gear", m), "gear")))(
        masses
    )
    np.testing.assert_allclose(batched, eager, rtol=1e-14)


def _grid_inertias(pair, which, n=41):
    """Inertia and feasibility of the webbed body over a grid of its two rule fields."""
    teeth = jg.gear_teeth(pair, which)
    gear = getattr(pair, which)
    # the bounds stated in docs/model.md: rim 1.2 to 2.5 tooth heights, hub 1.5 to 2 bores
    (t0, t1), (k0, k1) = (1.2, 2.5), (1.5, 2.0)
    fields = jg.WebbedBody.__dataclass_fields__
    assert (fields["rim_ratio"].metadata["bounds"], fields["hub_ratio"].metadata["bounds"]) == (
        (t0, t1),
        (k0, k1),
    )
    t, k = np.meshgrid(np.linspace(t0, t1, n), np.linspace(k0, k1, n))

    def one(t, k):
        blank = jg.WebbedBody(t, k).blank(teeth, gear.mass, gear.bore_radius)
        ok = (blank.web_thickness >= 0) & (blank.web_thickness <= teeth.face_width)
        return blank.inertia, ok & (blank.hub_radius < blank.rim_inner_radius)

    inertia, ok = jax.vmap(one)(jnp.asarray(t.ravel()), jnp.asarray(k.ravel()))
    return np.asarray(inertia)[np.asarray(ok)]


@pytest.mark.parametrize("mass", [1.45, 1.25])
def test_inertia_range_bounds_a_grid_of_the_rules(pair, mass):
    """The range's ends are the extremes of a brute-force grid over the bounds of
    rim_ratio and hub_ratio (at 1.25 kg the largest hubs leave no mass for a web, so the
    smallest inertia lies on that edge), its blanks meet the mass within the bounds, and
    the preset's 0.65-of-a-disc gear inertia lies below it."""
    p = _with_mass(pair, "gear", mass)
    r = jg.inertia_range(p, "gear")
    grid = _grid_inertias(p, "gear")
    assert float(r.minimum) < float(jg.body_inertia(p, "gear")) < float(r.maximum)
    assert float(r.minimum) <= grid.min() * (1 + 1e-12) and grid.max() <= float(r.maximum) * (
        1 + 1e-12
    )
    assert grid.min() == pytest.approx(float(r.minimum), rel=5e-3)
    assert grid.max() == pytest.approx(float(r.maximum), rel=5e-3)
    for blank in (r.minimum_blank, r.maximum_blank):
        assert float(blank.mass) == pytest.approx(mass, rel=1e-12)
        assert -1e-15 <= float(blank.web_thickness) <= 32e-3
    assert 1.5152e-3 < float(r.minimum)


def _shaft_grid(pair, n=(21, 77, 21)):
    """Inertias of the shaft pinion (0.92 kg, 10.5 mm seat) over a grid of its three rules,
    NaN where the rules cannot make the mass: the blanks by `ShaftBody.blank` under `vmap`
    (which skips its checks), the rules' limits checked here by hand (a coupling at least 0
    and at most as wide as its diameter and the journals' length)."""
    teeth = jg.gear_teeth(pair, "pinion")
    grid = [
        g.ravel()
        for g in np.meshgrid(
            *(
                np.linspace(*r, k)
                for r, k in zip(((0.5, 1.0), (0.06, 0.25), (1.5, 2.0)), n, strict=True)
            ),
            indexing="ij",
        )
    ]

    def blank(ratio, length, k):
        return jg.ShaftBody(ratio, length, k).blank(teeth, 0.92, SEAT)

    blanks = jax.jit(jax.vmap(blank))(*(jnp.asarray(g) for g in grid))
    width, r_c = np.asarray(blanks.coupling_width), np.asarray(blanks.coupling_radius)
    journals = grid[1] - float(teeth.face_width)
    ok = (width >= 0) & (width <= np.minimum(journals, 2 * r_c))
    return np.where(ok, np.asarray(blanks.inertia), np.nan)


def test_inertia_range_of_the_shaft_pinion(pair):
    """The extremes over the rules' bounds against a brute-force grid of feasible bodies;
    the calibrated inertia of the zhang2025_v1 preset (5.29e-5) lies below every buildable
    0.92 kg pinion."""
    seated = _with_bore(pair, "pinion", SEAT)
    r = jg.inertia_range(seated, "pinion", body=jg.ShaftBody())
    grid = _shaft_grid(pair)
    assert np.isfinite(grid).sum() > 50
    assert np.nanmin(grid) >= float(r.minimum) * (1 - 1e-9)
    assert np.nanmax(grid) <= float(r.maximum) * (1 + 1e-9)
    assert np.nanmin(grid) == pytest.approx(float(r.minimum), rel=2e-2)
    assert np.nanmax(grid) == pytest.approx(float(r.maximum), rel=2e-2)
    for blank in (r.minimum_blank, r.maximum_blank):
        assert float(blank.mass) == pytest.approx(0.92, rel=1e-12)
        assert 0.06 - 1e-12 <= float(blank.shaft_length) <= 0.25 + 1e-12
    assert 5.29e-5 < 8e-5 < float(r.minimum)
    narrow = jg.inertia_range(
        seated, "pinion", body=jg.ShaftBody(), ranges={"shaft_length": (0.18, 0.22)}
    )
    assert float(r.minimum) < float(narrow.minimum) < float(narrow.maximum) < float(r.maximum)


def test_a_pinion_seat_too_small_for_its_mass_is_refused(pair):
    """A 0.92 kg pinion on an 18 mm seat: no shaft of at most 250 mm with a coupling no
    wider than it is round makes the mass (the old shaft body put it in a 1 m shaft)."""
    with pytest.raises(ValueError, match=r"pinion\.mass = 0\.92 kg: no shaft of 60-250 mm"):
        jg.inertia_range(_with_bore(pair, "pinion", 9e-3), "pinion", body=jg.ShaftBody())


@pytest.mark.parametrize(
    "which, mass, body, message",
    [
        (
            "pinion",
            0.92,
            jg.WebbedBody,
            r"pinion\.mass = 0\.92 kg exceeds the 0\.1963 kg of a solid blank",
        ),
        (
            "gear",
            1.45,
            jg.ShaftBody,
            r"gear\.mass = 1\.45 kg is below the 4\.184 kg of the blank and a shaft of 200 mm",
        ),
        (
            "pinion",
            0.92,
            jg.ShaftBody,
            r"pinion\.mass = 0\.92 kg needs a coupling 54\.1 mm wide, more than its diameter 36",
        ),
        (
            "gear",
            0.8,
            jg.WebbedBody,
            r"gear\.mass = 0\.8 kg is below the 1\.23\d kg of the teeth, rim",
        ),
        ("gear", 2.5, jg.WebbedBody, r"gear\.mass = 2\.5 kg exceeds"),
    ],
)
def test_masses_that_cannot_be_met_are_refused(pair, which, mass, body, message):
    with pytest.raises(ValueError, match=message):
        jg.gear_blank(_with_mass(pair, which, mass), which, body=body())


@pytest.mark.parametrize(
    "body, message",
    [
        (
            lambda: jg.WebbedBody(hub_ratio=0.9),
            "hub_ratio must be above 1 .the bore must lie inside the hub",
        ),
        (
            lambda: jg.WebbedBody(hub_ratio=2.6),
            r"gear: the hub \(outside radius 52 mm = hub_ratio 2\.6",
        ),
        (lambda: jg.WebbedBody(rim_ratio=0.0), "rim_ratio must be above 0"),
        (lambda: jg.WebbedBody(density=-1.0), "density must be positive"),
        (lambda: jg.ShaftBody(shaft_ratio=0.0), "shaft_ratio must be above 0"),
        (lambda: jg.ShaftBody(shaft_length=0.03), "shaft_length 30 mm must exceed the face"),
    ],
)
def test_bad_rules_are_refused(pair, body, message):
    mass = 3.0 if isinstance(body(), jg.ShaftBody) else 1.45
    with pytest.raises(ValueError, match=message):
        jg.gear_blank(_with_mass(pair, "gear", mass), "gear", body=body())


def test_bad_arguments_are_refused(pair):
    with pytest.raises(ValueError, match="which must be 'pinion' or 'gear'"):
        jg.gear_blank(pair, "wheel")
    with pytest.raises(ValueError, match="no bounded field 'density'"):
        jg.inertia_range(pair, "gear", ranges={"density": (7000, 8000)})
    with pytest.raises(ValueError, match="need low <= high"):
        jg.inertia_range(pair, "gear", ranges={"hub_ratio": (2.0, 1.5)})
    with pytest.raises(
        ValueError, match=r"gear\.mass = 0\.9 kg is below"
    ):  # even the lightest rules
        jg.inertia_range(_with_mass(pair, "gear", 0.9), "gear")


# --- configuration ---


def test_preset_keeps_its_inertias():
    """Existing results do not change: the preset states its inertias and no body."""
    cfg = jg.load_config("zhang2025_v0")
    assert "body" not in cfg["gear"] and "body" not in cfg["pinion"]
    assert jg.gear_pair_from_config(cfg).inertias() == (1.0035e-4, 1.5152e-3)


def test_body_keys_give_the_inertia(tmp_path):
    path = tmp_path / "bodies.toml"
    path.write_text(
        '[pinion]\nbody = "shaft"\nbody_shaft_length = 0.22\nbore_radius = 10.5e-3\n'
        '[gear]\nbody = "webbed"\nbody_hub_ratio = 1.6\n'
    )
    cfg = jg.load_config("zhang2025_v0", path)
    assert "inertia" not in cfg["gear"] and "inertia" not in cfg["pinion"]
    pair = jg.gear_pair_from_config(cfg)
    plain = zhang_pair()
    expected = (
        jg.body_inertia(
            _with_bore(plain, "pinion", SEAT), "pinion", body=jg.ShaftBody(shaft_length=0.22)
        ),
        jg.body_inertia(plain, "gear", body=jg.WebbedBody(hub_ratio=1.6)),
    )
    np.testing.assert_allclose(pair.inertias(), expected, rtol=1e-15)
    # an inertia given later overrides the body model, and a body model a preset's inertia
    cfg = jg.load_config("zhang2025_v0", path, ["gear.inertia=2e-3"])
    assert cfg["gear"] == {**cfg["gear"], "inertia": 2e-3} and "body" not in cfg["gear"]
    assert "body_hub_ratio" not in cfg["gear"]
    assert jg.gear_pair_from_config(cfg).gear.inertia == 2e-3
    cfg = jg.load_config("zhang2025_v0", overrides=["gear.body=webbed", "gear.body_rim_ratio=1.5"])
    assert "inertia" not in cfg["gear"]
    got = jg.gear_pair_from_config(cfg).gear.inertia
    assert got == pytest.approx(
        float(jg.body_inertia(plain, "gear", body=jg.WebbedBody(1.5))), rel=1e-15
    )


@pytest.mark.parametrize(
    "text, overrides, message",
    [
        (
            '[gear]\nbody = "webbed"\ninertia = 1e-3\n',
            [],
            r"\[gear\] in .* gives both inertia and a body model",
        ),
        ("", ["gear.body=disc"], r"gear\.body = 'disc': expected one of 'webbed', 'shaft'"),
        (
            "",
            ["gear.body_hub_ratio=1.6"],
            r"gear\.body_hub_ratio is a field of a body model: set gear\.body",
        ),
        (
            "",
            ["gear.body=webbed", "gear.body_shaft_ratio=1"],
            r"gear\.body_shaft_ratio is not a field of body 'webbed'",
        ),
        ("", ["pinion.body=webbed"], r"pinion\.body = 'webbed': pinion\.mass = 0\.92 kg exceeds"),
        (
            "",
            ["gear.body=webbed", "gear.body_density=abc"],
            r"gear\.body_density .*expected a number",
        ),
        ("", ["gear.bodyy=webbed"], "unknown key 'gear.bodyy'"),
    ],
)
def test_bad_body_keys_are_refused(tmp_path, text, overrides, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        jg.gear_pair_from_config(jg.load_config("zhang2025_v0", path, overrides))


def test_the_command_line_takes_a_body(tmp_path):
    """`tvms` builds the pair (the inertia does not enter the stiffness) and reports a bad
    body model as one line naming it."""
    from typer.testing import CliRunner

    from jaxgear._cli._app import app

    runner = CliRunner()
    args = ["tvms", "--preset", "zhang2025_v0", "--json"]
    shaft = ["--set", "pinion.body=shaft", "--set", "pinion.bore_radius=10.5e-3"]
    done = runner.invoke(app, [*args, "--set", "gear.body=webbed", *shaft])
    assert done.exit_code == 0, done.output
    bad = runner.invoke(app, [*args, "--set", "pinion.body=webbed"])
    assert bad.exit_code == 2
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: pinion.body = 'webbed': pinion.mass")
