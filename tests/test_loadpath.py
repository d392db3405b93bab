"""Load paths (wrinkletk.loadpath): the contract every protocol implements, and the two protocols."""

import pytest

from wrinkletk.loadpath import LOAD_PATHS, LoadPath, LoadState, Monotonic, Sequential, load_path
from wrinkletk.scene import Scene, SceneError


@pytest.mark.parametrize("name", sorted(LOAD_PATHS))
def test_every_protocol_keeps_the_contract(name):
    cls = LOAD_PATHS[name]
    assert issubclass(cls, LoadPath) and cls.name == name
    eps = (0.05, 0.08)
    sy = 0.1 if cls.stretches else 0.0
    assert cls.check(eps, sy) is None
    path = cls(eps, sy)
    steps = path.steps(0.01)
    assert steps[0].t0 == 0.0 and steps[0].d_max == 0.01
    t = 0.0
    for st in steps:  # pseudo-time targets increase through the steps
        assert all(x > t for x in st.targets) and list(st.targets) == sorted(st.targets) and st.period > 0
        t = st.targets[-1]
    for e in eps:  # the listed expansions are reached at their pseudo times
        assert path.at(e).eps_p == e
    stages = path.stages(3)
    assert len(stages) == sum(len(st.targets) for st in steps)  # one snapshot per target in both models
    assert all(len(s.loads) == len(s.labels) and isinstance(s.loads[0], LoadState) for s in stages)
    assert path.at(steps[-1].targets[-1]) == stages[-1].loads[-1]  # the models end at the same load


def test_monotonic_and_sequential_paths():
    m = Monotonic([0.05, 0.08])
    assert m.at(0.07) == LoadState(0.07, 0.0) and not m.stretches
    assert [s.loads for s in m.stages()] == [(LoadState(0.05),), (LoadState(0.08),)]
    q = Sequential([0.05, 0.08], 0.1)
    assert q.at(0.04).stretch_y == pytest.approx(0.05) and q.at(0.08) == LoadState(0.08, 0.1)
    assert q.at(0.58) == LoadState(0.08, pytest.approx(0.05)) and q.at(1.08) == LoadState(0.08, 0.0)
    assert [s.targets for s in q.steps(0.01)] == [(0.05, 0.08), (1.08,)]
    rel = q.stages(4)[-1]
    assert rel.reseed and [ls.stretch_y for ls in rel.loads] == pytest.approx([0.075, 0.05, 0.025, 0.0])
    assert q.stages(4)[0].loads == (LoadState(0.05, 0.1),) and not q.stages(4)[0].reseed


def test_scene_protocols_come_from_the_registry():
    sc = Scene.default()
    assert isinstance(load_path(sc.loading), LOAD_PATHS[sc.loading.protocol])
    with pytest.raises(SceneError, match="needs a stretch_y > 0"):
        sc.with_overrides(["loading.protocol='sequential'"])
    with pytest.raises(SceneError, match="only used by protocol"):
        sc.with_overrides(["loading.stretch_y=0.1"])
    q = sc.with_overrides(["loading.protocol='sequential'", "loading.stretch_y=0.1"])
    assert isinstance(load_path(q.loading), Sequential)
