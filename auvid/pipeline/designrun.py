"""``auvid.design``: identified models in, nominal and robust PD gains with the margins of
every gain set on both models out, as one :class:`Design`::

    d = auvid.design(run, f0_hz=0.5)            # or auvid.design("model.json"), (g0, g3)
    d.nominal, d.robust, d.margins.nominal.third_order.phase_margin_deg
    d.to_dict()                                  # the design report
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from auvid.analysis.decomposition import ErrorModel, error_model
from auvid.analysis.l2 import L2Distance, l2_report
from auvid.config import DesignSettings
from auvid.errors import DesignError
from auvid.gains import (
    Gains,
    MarginTable,
    PlantMargins,
    RobustDesign,
    Verification,
    margins,
    nominal_gains,
    robust_gains,
    routh_check,
)
from auvid.models import ModelPair, SecondOrderModel, ThirdOrderModel
from auvid.pipeline.fitrun import FitRun
from auvid.threads import one_thread

__all__ = ["Design", "design"]

DesignSource = FitRun | ModelPair | SecondOrderModel | str | Path


@dataclass(frozen=True)
class Design:
    """Everything ``auvid design`` reports for one model pair.

    ``margins``: Table 2, one row per gain set (``margins.nominal``, ``.robust``, ``.given``),
    each on ``second_order`` and ``third_order``. ``verification``: each gain set on the
    third-order plant, by Routh (26) and by its closed-loop poles.
    """

    settings: DesignSettings
    models: ModelPair
    nominal: Gains
    robust: RobustDesign | None
    given: Gains | None
    error_model: ErrorModel | None
    l2: L2Distance | None
    margins: MarginTable
    verification: dict[str, Verification]
    warnings: tuple[str, ...] = ()

    @property
    def second_order(self) -> SecondOrderModel:
        return self.models.second_order

    @property
    def third_order(self) -> ThirdOrderModel | None:
        return self.models.third_order

    def gain_sets(self) -> dict[str, Gains]:
        """The gain sets designed or given, in table order."""
        out = {"nominal": self.nominal}
        if self.robust is not None and self.robust.gains is not None:
            out["robust"] = self.robust.gains
        if self.given is not None:
            out["given"] = self.given
        return out

    def to_dict(self) -> dict[str, Any]:
        """The design report (schema ``auvid.design/1``)."""
        from auvid.report.designreport import design_report

        return design_report(self)

    def __repr__(self) -> str:
        rb = self.robust.gains if self.robust is not None else None
        robust = f", robust Kp = {rb.Kp:.3f}, Kd = {rb.Kd:.3f}" if rb else ""
        return (
            f"<Design f0 = {self.settings.f0_hz:g} Hz, D = {self.settings.damping:.4f}: nominal "
            f"Kp = {self.nominal.Kp:.3f}, Kd = {self.nominal.Kd:.3f}{robust}>"
        )

    def _repr_markdown_(self) -> str:
        from auvid.report.notebook import design_markdown

        return design_markdown(self.to_dict())

    def _repr_html_(self) -> str:
        from auvid.report.notebook import design_html

        return design_html(self.to_dict())


def _models(source: DesignSource, third: ThirdOrderModel | None) -> ModelPair:
    if isinstance(source, FitRun):
        return source.models
    if isinstance(source, ModelPair):
        return source
    if isinstance(source, SecondOrderModel):
        return ModelPair(source, third, "arguments")
    if isinstance(source, str | Path):
        from auvid.modelfile import load_model_file

        return load_model_file(source)
    raise DesignError(
        f"cannot design from {type(source).__name__}: give a FitRun, a ModelPair, a "
        "SecondOrderModel (and ThirdOrderModel) or a model file"
    )


@one_thread
def design(
    source: DesignSource,
    third: ThirdOrderModel | None = None,
    *,
    f0_hz: float | None = None,
    damping: float | None = None,
    safety: float | None = None,
    given: Gains | None = None,
    settings: DesignSettings | None = None,
) -> Design:
    """Nominal (19) and robust (21)-(23) PD gains, margins of every gain set on both models,
    and their verification on the third-order plant.

    ``source``: a :class:`FitRun` (its config's ``[design]`` gives the default settings), a
    :class:`ModelPair`, a second-order model (with ``third``), or a model file / fit report.
    ``given``: gains to assess beside the designed ones.
    """
    models = _models(source, third)
    base = settings or (source.config.design if isinstance(source, FitRun) else DesignSettings())
    over = {
        k: v
        for k, v in (("f0_hz", f0_hz), ("damping", damping), ("safety", safety))
        if v is not None
    }
    st = replace(base, **over)
    g0, g3 = models.second_order, models.third_order
    nominal = nominal_gains(g0, st.f0_hz, st.damping)
    em = error_model(g3, g0) if g3 is not None and g3.b1 != 0 else None  # b1 = 0: no (7)
    robust = robust_gains(em, st.f0_hz, st.damping, st.safety) if em is not None else None
    sets: dict[str, Gains] = {"nominal": nominal}
    if robust is not None and robust.gains is not None:
        sets["robust"] = robust.gains
    if given is not None:
        sets["given"] = given
    rows = {
        name: PlantMargins(margins(g0, k), margins(g3, k) if g3 is not None else None)
        for name, k in sets.items()
    }
    table = MarginTable(rows["nominal"], rows.get("robust"), rows.get("given"))
    verification: dict[str, Verification] = {}
    notes: list[str] = []
    if em is not None and g3 is not None:
        for name, k in sets.items():
            m3 = rows[name].third_order
            assert m3 is not None
            verification[name] = Verification(routh_check(em, k), m3.closed_loop_poles)
            if not verification[name].stable:
                notes.append(f"{name} gains do not stabilise the third-order model")
        if g0.is_stable() and not g3.is_stable():
            notes.append("the second-order model is stable but the third-order model is not")
    for name, row in rows.items():
        if not row.second_order.stable:
            notes.append(f"{name} gains do not stabilise the second-order model")
    return Design(
        settings=st,
        models=models,
        nominal=nominal,
        robust=robust,
        given=given,
        error_model=em,
        l2=l2_report(g0, g3) if g3 is not None else None,
        margins=table,
        verification=verification,
        warnings=tuple(notes),
    )
