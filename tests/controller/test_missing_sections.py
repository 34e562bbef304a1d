"""A bundle without its valve or friction section cannot drive the controller or the closed loop:
one line naming the section and the command that makes it (issue 7, partial bundles)."""

from __future__ import annotations

import pytest

from servopneu.controller import CascadeController, closed_loop
from servopneu.plant import Bundle, MissingSectionError


@pytest.mark.parametrize("missing, command", [("friction", "identify friction"), ("valve", "identify valve")])
def test_controller_names_the_missing_section_and_its_command(missing, command):
    partial = Bundle.paper().replace(**{missing: None})
    with pytest.raises(MissingSectionError) as info:
        CascadeController(partial)
    message = str(info.value)
    assert f"no '{missing}' section" in message and command in message and "\n" not in message


def test_closed_loop_plant_needs_friction():
    controller = CascadeController(Bundle.paper())
    with pytest.raises(MissingSectionError, match="no 'friction' section .*identify friction"):
        closed_loop(Bundle.paper().replace(friction=None), controller, "paper-polynomial", t_end=0.1)
