"""The obstacle part of the request models and its conversion: one API list per domain primitive, validation that
names the item, the robot's dimension, and generated scenes in the same form."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

from service.app.requests import OBSTACLE_SPECS, PRIMITIVES_FORM, WorkspaceCreate, WorkspaceSpec
from service.app.scenes import obstacles_spec
from service.app.workspaces import build_workspace
from service.errors import InvalidWorkspaceError
from service.robots import load_robot
from service.workspace import Box, Circle, Cylinder, Sphere
from service.workspace.primitives import PRIMITIVE_CLASSES

EXAMPLES = {Box: Box((0.5, 0.0, 0.2), (0.1, 0.2, 0.3), 0.3), Sphere: Sphere((0.0, 0.5, 0.4), 0.08),
            Cylinder: Cylinder((-0.4, 0.3, 0.3), 0.06, 0.5), Circle: Circle((0.7, 0.7), 0.1)}
"""One of every domain primitive: a new one without an example here fails the first test."""


def test_every_domain_primitive_has_an_api_list_and_a_workspace_field():
    assert set(EXAMPLES) == set(PRIMITIVE_CLASSES)
    assert set(OBSTACLE_SPECS) == {cls.api_key for cls in PRIMITIVE_CLASSES}
    assert set(OBSTACLE_SPECS) <= set(WorkspaceSpec.model_fields)
    for key, spec in OBSTACLE_SPECS.items():
        assert spec.api_key == key
    assert PRIMITIVES_FORM == "boxes/spheres/cylinders"


@pytest.mark.parametrize("primitive", EXAMPLES.values(), ids=lambda p: p.type_name)
def test_every_domain_primitive_parses_from_its_api_form(primitive):
    spec = WorkspaceSpec.model_validate({primitive.api_key: [primitive.to_api()]})
    item = getattr(spec, primitive.api_key)[0]
    assert isinstance(item, OBSTACLE_SPECS[primitive.api_key]) and item.primitive() == primitive
    robot = load_robot("planar2" if primitive.dim == 2 else "gen3")
    workspace = build_workspace(robot, spec, max_points=5000)
    assert workspace.primitives == (primitive,) and workspace.dim == primitive.dim


@pytest.mark.parametrize(("item", "location", "message"), [
    ({"center": [0.0, 0.0, 0.0], "radius": 0.1, "height": 0.0}, ("cylinders", 0, "height"), "greater than 0"),
    ({"center": [0.0, 0.0, 0.0], "radius": -0.1, "height": 0.2}, ("cylinders", 0, "radius"), "greater than 0"),
    ({"center": [0.0, 0.0, 0.0], "radius": math.nan, "height": 0.2}, ("cylinders", 0, "radius"), "finite number"),
    ({"center": [0.0, 0.0], "radius": 0.1, "height": 0.2}, ("cylinders", 0, "center"), "at least 3 items"),
    ({"center": [0.0, 0.0, 0.0, 0.0], "radius": 0.1, "height": 0.2}, ("cylinders", 0, "center"), "at most 3 items"),
    ({"center": [0.0, 0.0, 999.9], "radius": 0.1, "height": 1.0}, ("cylinders", 0), "within ±1000 m"),
    ({"center": [0.0, 0.0, 0.0], "radius": 0.1}, ("cylinders", 0, "height"), "Field required"),
    ({"center": [0.0, 0.0, 0.0], "radius": 0.1, "height": 0.2, "yaw": 0.0}, ("cylinders", 0, "yaw"), "Extra inputs"),
])
def test_bad_cylinders_name_the_item_and_field(item, location, message):
    with pytest.raises(ValidationError) as info:
        WorkspaceSpec.model_validate({"cylinders": [{"center": [0.1, 0.2, 0.3], "radius": 0.1, "height": 0.2}, item]
                                      if location[1] == 1 else [item]})
    errors = info.value.errors()
    assert len(errors) == 1 and errors[0]["loc"] == location and message in errors[0]["msg"], errors


def test_the_primitive_lists_are_one_form_and_counted_together():
    with pytest.raises(ValidationError, match="boxes and spheres and cylinders are all empty"):
        WorkspaceSpec.model_validate({"boxes": [], "spheres": [], "cylinders": []})
    with pytest.raises(ValidationError, match="cylinders is empty"):
        WorkspaceSpec.model_validate({"cylinders": []})
    with pytest.raises(ValidationError, match="got points, boxes/spheres/cylinders"):
        WorkspaceSpec.model_validate({"points": [[0.0, 0.0, 0.0]], "cylinders": [EXAMPLES[Cylinder].to_api()]})
    many = [EXAMPLES[Cylinder].to_api()] * 200
    with pytest.raises(ValidationError, match="200 spheres and 200 cylinders; expected at most 256 together"):
        WorkspaceSpec.model_validate({"spheres": [EXAMPLES[Sphere].to_api()] * 200, "cylinders": many})


def test_cylinders_are_3d():
    spec = WorkspaceSpec.model_validate({"cylinders": [EXAMPLES[Cylinder].to_api()]})
    with pytest.raises(InvalidWorkspaceError, match=r"plans in 2-D: give spheres with 2-D centres \(circles\); "
                                                     r"cylinders are 3-D"):
        build_workspace(load_robot("planar2"), spec, max_points=5000)


def test_mixed_lists_keep_their_order_boxes_spheres_cylinders():
    spec = WorkspaceSpec.model_validate({key: [EXAMPLES[cls].to_api()] for cls, key in
                                         ((Cylinder, "cylinders"), (Sphere, "spheres"), (Box, "boxes"))})
    workspace = build_workspace(load_robot("gen3"), spec, max_points=5000)
    assert workspace.primitives == (EXAMPLES[Box], EXAMPLES[Sphere], EXAMPLES[Cylinder])


def test_generated_primitives_in_the_api_form_parse_back():
    body = obstacles_spec([EXAMPLES[Box], EXAMPLES[Cylinder], EXAMPLES[Sphere]])
    assert list(body) == ["boxes", "spheres", "cylinders"]
    spec = WorkspaceSpec.model_validate(body)
    assert build_workspace(load_robot("gen3"), spec, 5000).primitives == (
        EXAMPLES[Box], EXAMPLES[Sphere], EXAMPLES[Cylinder])
    assert obstacles_spec([EXAMPLES[Circle]]) == {"spheres": [{"center": [0.7, 0.7], "radius": 0.1}]}


def test_the_openapi_examples_of_post_workspaces_are_valid_and_show_every_primitive_list():
    examples = WorkspaceCreate.model_config["json_schema_extra"]["examples"]
    for example in examples:
        WorkspaceCreate.model_validate(example)
    shown = {key for example in examples for key in example if key in OBSTACLE_SPECS}
    assert shown == set(OBSTACLE_SPECS)
