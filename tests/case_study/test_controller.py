"""What the case study's controller sees: the encoder and the object, never x2."""

from __future__ import annotations

import pytest

from mic_controller import case_study as cs
from mic_controller.case_study import CaseStudy
from mic_controller.core.laws import Law


@pytest.mark.parametrize("law", [Law.MIC, Law.OIC])
@pytest.mark.parametrize("in_contact", [False, True])
def test_the_controller_never_sees_the_end_effector_position_x2(law: Law, in_contact: bool) -> None:
    gain = cs.controller_gain(CaseStudy(law=law), in_contact)
    assert gain[[cs.X2, cs.V2, cs.F, cs.FDOT]] == pytest.approx(0.0, abs=1e-6)
    # MIC feeds back the encoder (x1, x1'); OIC only the object (x3, x3').
    if law is Law.MIC:
        assert abs(gain[cs.X1]) > 1.0 and abs(gain[cs.V1]) > 1.0
    else:
        assert gain[[cs.X1, cs.V1]] == pytest.approx(0.0, abs=1e-6)
