"""The deprecated module paths of the shape functions and the smoothing cells
(``skfem_meshfree.rk``, ``kernels``, ``integration.smoothing``) and the package
``skfem_meshfree.shape`` give the objects of their new modules."""
import importlib

import pytest

ALIASES = {
    "skfem_meshfree.rk": {
        "coupled_shape_functions": ("shape.rk", "coupled_shape_functions"),
        "radii_table": ("supports", "radii_table"),
        "_coupled_kernel": ("shape.rk", "coupled_kernel"),
        "_direction_scale": ("shape.rk", "_direction_scale"),
        "_values_2d_linear": ("shape.rk_linear", "values_2d_linear"),
        "_values_3d_linear": ("shape.rk_linear", "values_3d_linear"),
        "monomial_exponents": ("shape.moments", "monomial_exponents"),
        "solve_moment_system": ("shape.moments", "solve_moment_system"),
        "PIVOT_TOL": ("shape.moments", "PIVOT_TOL"),
        "_ldl3": ("shape.moments", "ldl3"),
        "_ldl4": ("shape.moments", "ldl4"),
        "_pivoted_cholesky": ("shape.moments", "pivoted_cholesky"),
        "_solve_basic": ("shape.moments", "solve_basic"),
        "_solve_moments": ("shape.moments", "solve_moments"),
        "_monomials": ("shape.moments", "monomials"),
        "_monomial_values": ("shape.moments", "monomial_values"),
        "FASTMATH": ("shape.windows", "FASTMATH"),
        "_max_row_length": ("_csr", "max_row_length"),
    },
    "skfem_meshfree.kernels": {
        k: ("shape.windows", k) for k in (
            "FASTMATH", "KERNELS", "parse_kernel", "spline", "window", "window_and_gradient",
            "window_value", "_iso_window_value", "_directional_window_value", "_window_many")
    },
    "skfem_meshfree.integration.smoothing": {
        "zone_pieces": ("integration.pieces", "zone_pieces"),
        "pieces_2d": ("integration.pieces", "pieces_2d"),
        "_sides_2d": ("integration.pieces", "sides_2d"),
        "_side_points_2d": ("integration.pieces", "side_points_2d"),
        "_edge_keys_2d": ("integration.pieces", "edge_keys_2d"),
        "_facets_follow_cells": ("integration.pieces", "facets_follow_cells"),
        "_compact_ids": ("integration.pieces", "compact_ids"),
        "pieces_hex": ("integration.pieces_3d", "pieces_hex"),
        "pieces_tet": ("integration.pieces_3d", "pieces_tet"),
        "Pieces": ("integration.pieces_base", "Pieces"),
        "segment_rule": ("integration.pieces_base", "segment_rule"),
        "_finish": ("integration.pieces_base", "finish_pieces"),
        "SmoothedCells": ("shape.smoothed", "SmoothedCells"),
        "smoothed_gradients": ("shape.smoothed", "smoothed_gradients"),
        "smoothed_cell_layout": ("shape.smoothed", "smoothed_cell_layout"),
        "_smoothed_cell_fill": ("shape.smoothed", "_smoothed_cell_fill"),
    },
    "skfem_meshfree.shape": {
        "CoupledShapeFunctions": ("shape.coupled", "CoupledShapeFunctions"),
        "Eq3Terms": ("shape.coupled", "CoupledTerms"),
        "SmoothedCells": ("shape.smoothed", "SmoothedCells"),
        "coupled_shape_functions": ("shape.rk", "coupled_shape_functions"),
        "monomial_exponents": ("shape.moments", "monomial_exponents"),
        "parse_kernel": ("shape.windows", "parse_kernel"),
        "InconsistentMomentError": ("errors", "InconsistentMomentError"),
        "SupportTooLargeError": ("errors", "SupportTooLargeError"),
    },
}


@pytest.mark.parametrize("old", sorted(ALIASES))
def test_old_paths_give_the_new_objects(old):
    mod = importlib.import_module(old)
    for name, (new_mod, new_name) in ALIASES[old].items():
        new = importlib.import_module(f"skfem_meshfree.{new_mod}")
        assert getattr(mod, name) is getattr(new, new_name), (old, name)


def test_deprecated_modules_say_so():
    for old in ("skfem_meshfree.rk", "skfem_meshfree.kernels",
                "skfem_meshfree.integration.smoothing"):
        doc = importlib.import_module(old).__doc__
        assert doc.startswith("Deprecated alias of") and "kept for one release" in doc
