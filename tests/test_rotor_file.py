"""Rotor definition file: the shipped files load, bad input gives a ValueError naming the field."""
from pathlib import Path

import numpy as np
import pytest

from fmu_rotor.assembly import assemble, reduce_massless
from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, load_rotor_file, load_rotor_text

ROOT = Path(__file__).resolve().parents[1]

MINIMAL = """
[materials.steel]
E = 211e9
G = 81.2e9
rho = 7810
[shaft]
nodes = [0.0, 0.01, 0.02, 0.03]
outer_diameter = [0.008, 0.008, 0.008]
material = "steel"
[[disk]]
name = "compressor"
node = 1
mass = 0.035
Ip = 9.0e-6
Id = 5.5e-6
[[bearing]]
name = "compressor_bearing"
node = 3
kxx = 3.0e6
kyy = 3.0e6
cxx = 0.0
cyy = 0.0
[[unbalance]]
node = 1
magnitude = 0.2
phase = 0.0
"""


def test_issue_example_parses():
    d = load_rotor_text(MINIMAL)
    assert d.shaft.n_elements == 3
    assert d.station_names == ["compressor_bearing"]
    assert d.bearings[0].kxx == 3.0e6 and d.bearings[0].kxy == 0.0
    assert d.unbalances[0].me_kg_m == pytest.approx(0.2e-6)  # 0.2 g mm = 0.2e-6 kg m
    assert d.shaft.inner_diameter == (0.0, 0.0, 0.0)
    assert not d.gravity.enabled and d.damping.type == "none"


def test_default_turbocharger_matches_seed_001_table_1():
    d = load_rotor_file(DEFAULT_ROTOR_FILE)
    assert d.shaft.n_elements == 20
    assert d.shaft.nodes[-1] - d.shaft.nodes[0] == pytest.approx(0.100)
    m = assemble(d)
    r = np.zeros(m.ndof)
    r[0::4] = 1.0
    total = r @ m.M @ r  # rigid translation mass
    assert 0.065 < total < 0.075
    assert d.station_names == ["compressor_bearing", "turbine_bearing"]
    assert d.probe_names == ["compressor_nose"]
    # overhung wheels: compressor before the first bearing, turbine after the second
    nodes = {x.name: x.node for x in d.disks}
    b = [x.node for x in d.bearings]
    assert nodes["compressor"] < b[0] < b[1] < nodes["turbine"]
    link = ROOT / "examples" / "default_turbocharger_rotor.toml"
    assert link.is_symlink() and link.resolve() == Path(DEFAULT_ROTOR_FILE).resolve()


def test_laval_example_has_paper_shaft_stiffness():
    """[Schweizer] App. C.2.1: c_shaft = 3000 N/mm between disk and journals."""
    d = load_rotor_file(ROOT / "examples" / "laval_rotor.toml")
    red = reduce_massless(assemble(d))
    K = red.K
    # coordinates left: x, y of journals and disk; find the disk x index via T
    T = red.T
    disk_x = int(np.argmax(np.abs(T[4 * 1, :])))
    journals = [int(np.argmax(np.abs(T[row, :]))) for row in (0, 1, 8, 9)]
    # fix journals, unit force on the disk -> deflection 1/c_shaft
    free = [i for i in range(K.shape[0]) if i not in journals]
    f = np.zeros(len(free))
    f[free.index(disk_x)] = 1.0
    u = np.linalg.solve(K[np.ix_(free, free)], f)
    assert 1.0 / u[free.index(disk_x)] == pytest.approx(3.0e6, rel=1e-9)
    total_mass = sum(x.mass for x in d.disks) + sum(p.mass for p in d.point_masses)
    assert total_mass == pytest.approx(0.11)
    assert d.unbalances[0].magnitude == 0.2


def _replace(old, new, text=MINIMAL):
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    "text, fragment",
    [
        (_replace("mass = 0.035", "mas = 0.035"), "unknown key 'mas' in [[disk]] #1"),
        (_replace("cyy = 0.0", "cyy = 0.0\nkzz = 1.0"), "unknown key 'kzz' in [[bearing]] #1"),
        (MINIMAL + "\n[solver]\nx = 1\n", "unknown top-level key or table 'solver'"),
        (_replace("rho = 7810", "rho = 7810\nnu = 0.3"), "unknown key 'nu' in [materials.steel]"),
        (_replace("mass = 0.035", 'mass = "heavy"'), "[[disk]] #1 mass must be a number"),
        (_replace("mass = 0.035", "mass = -0.035"), "[[disk]] #1 mass must be >= 0"),
        (_replace("node = 1\nmass", "node = 4\nmass"), "[[disk]] #1 node = 4 is out of range"),
        (_replace("node = 3", "node = 1.5"), "[[bearing]] #1 node must be an integer"),
        (_replace("outer_diameter = [0.008, 0.008, 0.008]", "outer_diameter = [0.008, 0.008]"),
         "outer_diameter has 2 entries, expected one per element (3)"),
        (_replace("outer_diameter = [0.008, 0.008, 0.008]", "outer_diameter = [0.008, 0.0, 0.008]"),
         "outer_diameter[1] must be > 0"),
        (_replace("nodes = [0.0, 0.01, 0.02, 0.03]", "nodes = [0.0, 0.02, 0.01, 0.03]"), "strictly increasing"),
        (_replace('material = "steel"', 'material = "titanium"'), "'titanium' is not defined"),
        (_replace("E = 211e9", "E = nan"), "[materials.steel] E must be finite"),
        (_replace("kxx = 3.0e6", "kxx = inf"), "kxx must be finite"),
        (_replace("outer_diameter = [0.008, 0.008, 0.008]",
                  "outer_diameter = [0.008, 0.008, 0.008]\ninner_diameter = 0.009"),
         "inner_diameter[0] = 0.009 must be smaller"),
        (_replace("[[bearing]]\nname = \"compressor_bearing\"", "[[bearing]]"), "missing key 'name' in [[bearing]] #1"),
        (MINIMAL + "\n[gravity]\ng = 9.81\nvector = [0.0, -9.81]\n", "[gravity] needs exactly one"),
        (MINIMAL + "\n[speed]\nstart_speed = 0.0\nend_speed = 100.0\n", "give 'ramp_time'"),
        (MINIMAL + "\n[damping]\ntype = \"viscous\"\n", "[damping] type must be"),
        (MINIMAL + "\n[damping]\ntype = \"modal\"\n", "missing key 'ratio' in [damping]"),
        (MINIMAL + "\n[probe]\nname = \"nose\"\nnode = 0\n", "write [[probe]]"),
        (MINIMAL + "\n[[probe]]\nname = \"nose\"\nnode = 9\n", "[[probe]] #1 node = 9 is out of range"),
        (MINIMAL + "\n[[bearing]]\nname = \"compressor_bearing\"\nnode = 0\n", "duplicate bearing name"),
        ("[shaft\n", "invalid TOML"),
    ],
)
def test_bad_files_name_the_field(text, fragment):
    with pytest.raises(ValueError) as exc:
        load_rotor_text(text)
    assert fragment in str(exc.value)


def test_optional_sections():
    text = MINIMAL + """
[[point_mass]]
node = 2
mass = 0.01
[[probe]]
name = "nose"
node = 0
[[support]]
node = 0
kxx = 1e5
kyy = 1e5
kxy = 2e4
[damping]
type = "modal"
ratio = 0.02
[gravity]
g = 9.81
[speed]
start_speed = 100.0
end_speed = 1100.0
acceleration = 500.0
start_time = 0.5
"""
    d = load_rotor_text(text)
    assert d.gravity.vector == (0.0, -9.81)
    assert d.speed.ramp_time == pytest.approx(2.0)
    assert d.speed.start_time == 0.5
    assert d.damping.ratio == 0.02
    assert d.supports[0].kxy == 2e4
    assert d.probe_names == ["nose"]


def test_missing_file_is_value_error(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        load_rotor_file(tmp_path / "nope.toml")


def test_mutated_files_only_raise_value_error():
    """Random type/value mutations of a valid file: either it loads or a ValueError says why."""
    import random

    values = ['"x"', "true", "-1", "0", "[1, 2]", "[]", "{a = 1}", "1e400", "nan", "[[1]]", '"steel"',
              "2", "[0.0, 0.01]", "-0.0", "3.5", "inf"]
    lines = MINIMAL.strip().splitlines()
    assignable = [i for i, line in enumerate(lines) if "=" in line]
    rng = random.Random(1234)
    n_loaded = n_rejected = 0
    for _ in range(600):
        mutated = list(lines)
        for _ in range(rng.randint(1, 3)):
            i = rng.choice(assignable)
            mutated[i] = mutated[i].split("=")[0] + "= " + rng.choice(values)
        try:
            load_rotor_text("\n".join(mutated))
            n_loaded += 1
        except ValueError as exc:
            assert str(exc)
            n_rejected += 1
    assert n_rejected > 300 and n_loaded > 0
