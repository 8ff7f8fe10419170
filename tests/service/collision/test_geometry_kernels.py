"""The compiled clearance of every domain primitive, from its ``kernel_row``, is its exact signed distance."""

from __future__ import annotations

import numpy as np
import pytest

from service.collision.geometry_kernels import primitive_arrays, primitive_clearance
from service.workspace import Box, Circle, Cylinder, Sphere
from service.workspace.primitives import PRIMITIVE_CLASSES

EXAMPLES = [Box((0.3, -0.2, 0.1), (0.2, 0.4, 0.2), 0.7), Sphere((0.1, 0.2, 0.3), 0.15),
            Cylinder((0.4, 0.4, 0.2), 0.1, 0.4), Circle((0.5, -0.6), 0.12)]


def test_the_examples_cover_every_domain_primitive():
    assert {type(p) for p in EXAMPLES} == set(PRIMITIVE_CLASSES)


@pytest.mark.parametrize("primitive", EXAMPLES, ids=lambda p: p.type_name)
def test_compiled_clearance_is_the_signed_distance(primitive):
    arrays = primitive_arrays([primitive])
    rng = np.random.default_rng(5)
    points = np.asarray(primitive.center_m) + rng.uniform(-0.5, 0.5, size=(500, primitive.dim))
    exact = primitive.signed_distance(points)
    padded = np.column_stack([points, np.zeros((len(points), 3 - primitive.dim))])
    compiled = np.array([primitive_clearance(x, y, z, *arrays) for x, y, z in padded])
    np.testing.assert_allclose(compiled, exact, atol=1e-12)
