"""The study's learning runs (``exogait.server.reproduce.learning``): which jobs it plans; the
runs themselves are checked through the quick run (``test_reproduce``)."""

from exogait.models.patient import Patient
from exogait.server import reproduce as rp
from exogait.server.reproduce import learning


def test_plan_learns_each_spec_once_and_12_deg_is_case_1() -> None:
    plan = learning.plan(rp.QUICK, Patient())
    starts = enumerate(rp.TABLE2_STARTS)
    assert plan.cases == [f"case {i + 1} [{k:g}, {t:g}]" for i, (k, t) in starts]
    assert list(plan.specs) == [*plan.cases, "table 3, 6 deg", "table 3, 18 deg"]
    assert plan.slopes == {6.0: "table 3, 6 deg", 12.0: plan.cases[0], 18.0: "table 3, 18 deg"}
    for name in plan.cases:
        assert plan.specs[name].slope_deg == rp.LEARN_SLOPE_DEG
    for slope, name in plan.slopes.items():
        spec = plan.specs[name]
        assert (spec.k0, spec.t0, spec.slope_deg) == (*rp.TABLE2_STARTS[0], slope)
        assert (spec.n_steps, spec.n_updates) == (rp.QUICK.learn_steps, rp.QUICK.n_updates)
