"""The paper's RCM variants and the (variant, controller, features) pairs its cases use.

Labels are the paper's legends. Each variant is a ``[rcm]`` table as a scenario file writes it.
"""

from __future__ import annotations

RCM_VARIANTS: dict[str, dict] = {
    "RCM 1 (s-plane)": {"model": "rcm1", "plane": "s", "n_rcm": 2},
    "RCM 1 (rcm-plane)": {"model": "rcm1", "plane": "rcm", "n_rcm": 2},
    "RCM 2 (0)": {"model": "rcm2", "n_rcm": 2, "closed_loop": False},
    "RCM 2": {"model": "rcm2", "n_rcm": 2, "closed_loop": True},
    "RCM 2 (N_rcm=3)": {"model": "rcm2", "n_rcm": 3, "closed_loop": True},
    "RCM 3 (0)": {"model": "rcm3", "n_rcm": 3, "closed_loop": False},
    "RCM 3": {"model": "rcm3", "n_rcm": 3, "closed_loop": True},
    "RCM 3 (N_rcm=2)": {"model": "rcm3", "n_rcm": 2, "closed_loop": True},
    "RCM 3 (Const. lambda)": {"model": "rcm3", "n_rcm": 3, "closed_loop": True, "const_lambda": True},
    "RCM 4 (VFI, 1 mm)": {"model": "vfi", "r_max": 1.0, "eta": 1.0},
}



def all_variants() -> dict[str, dict]:
    """:data:`RCM_VARIANTS`, and each RCM model registered by a plug-in under its name, with its
    ``example_options`` (what the matrix, the bench and ``rcmbench list`` run)."""
    from rcmbench.registry import RCM_MODELS, PluginError

    out = dict(RCM_VARIANTS)
    for name in RCM_MODELS.plugins:
        try:
            out[name] = {"model": name, **RCM_MODELS[name].example_options}
        except PluginError:  # a broken plug-in runs nowhere: ``rcmbench list`` says why
            continue
    return out


# (variant label, controller, feature set) for every run of Cases 1-5.
PAPER_PAIRS: list[tuple[str, str, str]] = [
    # Case 1: tangent-plane choice, QP 1
    ("RCM 1 (s-plane)", "qp1", "4dof"),
    ("RCM 1 (rcm-plane)", "qp1", "4dof"),
    # Case 2: N_rcm for RCM 3, QP 1
    ("RCM 3 (N_rcm=2)", "qp1", "4dof"),
    ("RCM 3", "qp1", "4dof"),
    # Case 3: open vs closed loop, QP 1 (RCM 1 s-plane as the open-loop RCM 1 is listed above)
    ("RCM 2 (0)", "qp1", "4dof"),
    ("RCM 3 (0)", "qp1", "4dof"),
    ("RCM 2", "qp1", "4dof"),
    # Case 4: controllers with closed-loop RCM 2; IK open loop
    ("RCM 2", "pi1", "4dof"),
    ("RCM 2", "pi2", "4dof"),
    ("RCM 2", "qp2", "4dof"),
    ("RCM 2", "qp3", "4dof"),
    ("RCM 2 (0)", "ik", "4dof"),
    # Case 5: 2-DoF servoing, QP 1
    ("RCM 2", "qp1", "2dof"),
    ("RCM 2 (N_rcm=3)", "qp1", "2dof"),
    ("RCM 3", "qp1", "2dof"),
    ("RCM 3 (Const. lambda)", "qp1", "2dof"),
]
