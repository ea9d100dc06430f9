"""The readings the tool makes where the paper is ambiguous or inconsistent.

Each entry says what the paper prints, what the tool does, why, and where the alternative is
selected. One home: the certificate, the README and the reports all list these.
"""

from __future__ import annotations

from pathlib import Path

from .certificate import Interpretation
from .config import Config, UrdfChain

__all__ = ["interpretations"]


def interpretations(config: Config) -> list[Interpretation]:
    v = config.verify
    out = [
        Interpretation(
            "Property (7)", "yᵀ(Ṁ − 2C)y = 0 for every y",
            "The paper prints '∃y'; the proof of Theorem 1 uses it for y = q̇ at every state, "
            "which needs ∀y (skew-symmetry)."),
        Interpretation(
            "Coriolis matrix C(q, q̇)", f"C from the Christoffel symbols of M "
            f"({'used' if config.arm.C_source == 'christoffel' else 'not used'})",
            "(7) holds for the Christoffel C; a printed C is checked against it.",
            alternative="the printed C", config_key="arm.C_source"),
        Interpretation(
            "Definition 1, second line", "|x_i| ≥ ε_i",
            "The paper repeats '|x_i| < ε_i' in the second line, which would contradict the "
            "first; the figure and the use in (2) need |x_i| ≥ ε_i."),
        Interpretation(
            "Workspace Ω", "a box in joint space, cut by half-spaces and a singularity margin",
            "Assumption 1 names Ω but the paper gives none; ‖Ĵ⁻ᵀM‖_M is printed as a sup over "
            "all of Rⁿ, where Ĵ is singular and the sup is infinite. Every supremum is taken "
            "over Ω.", config_key="workspace"),
        Interpretation(
            "(11)-(12)", "[I − Ĵᵀ(q)Ĵ⁻ᵀ(q_e)] g(q_e)" if v.k_j_form == "transpose"
            else "[I − Ĵ(q)Ĵ⁻ᵀ(q_e)] g(q_e) as printed",
            "Proposition 1 (13) has Ĵᵀ(q); only with it does Υ = Ĵ⁻ᵀ(q)ϑ reduce to "
            "Ĵ⁻ᵀ(q)g(q) − Ĵ⁻ᵀ(q_e)g(q_e).", alternative="printed", config_key="verify.k_j_form"),
        Interpretation(
            "μ̄ of (15)-(16)", "‖Υ(x̃)‖ ≤ μ̄‖s(x̃)‖ (norm form)" if v.mu_bar_form == "norm"
            else "componentwise |Υ_i| ≤ μ_i|s_i| as printed",
            "Componentwise, μ_i is infinite wherever x̃_i = 0 while Υ_i ≠ 0; the proof only uses "
            "the norm form (16) and sᵀΥ ≤ μ̄ sᵀs.", alternative="componentwise",
            config_key="verify.mu_bar_form"),
        Interpretation(
            "η of Theorem 1", "η with sup over Ω of ‖Ĵ⁻¹(q)‖ and ‖Ĵᵀ(q)‖",
            "η is printed with q-dependent norms; a constant is needed for (34), so each norm is "
            "replaced by its supremum over Ω."),
        Interpretation(
            "(33)", "symmetric part; T_s over "
            + ("every diagonal value the shaping allows, independent of q" if v.T_s_set ==
               "decoupled" else "T_s(x̃(q)) at the same q"),
            "(K_p + Ĵ⁻ᵀK_vĴ⁻¹ − μ̄I)T_s is not symmetric, so '>' is read for its symmetric part. "
            "A zero entry of T_s (a saturated axis) makes the symmetric part of (37) singular, "
            "or indefinite when the axes are coupled, so (37) cannot be positive definite "
            "there; (33) is required on the axes where T_s is non-zero.",
            alternative="coupled" if v.T_s_set == "decoupled" else "decoupled",
            config_key="verify.T_s_set"),
        Interpretation(
            "K_v term of (33)", "Ĵ⁻ᵀK_vĴ⁻¹ as printed" if v.kv_term_33 == "printed"
            else "αĴ⁻ᵀK_vĴ⁻¹, the Hessian term of (36)",
            "(36) has α∫sᵀĴ⁻ᵀK_vĴ⁻¹dx̃, whose Hessian term carries α; (37), and with it (33), "
            "print it without α (the audit reports the difference).",
            alternative="alpha" if v.kv_term_33 == "printed" else "printed",
            config_key="verify.kv_term_33"),
        Interpretation(
            "Ĵ the controller uses", "∂x̂/∂q of the estimated kinematics"
            if config.estimate.jacobian_source == "derived" else "the printed Ĵ(q)",
            "The paper prints Ĵ(q) and describes the estimated lengths; the tool derives Ĵ and "
            "checks a printed one against it.",
            alternative="printed" if config.estimate.jacobian_source == "derived"
            else "derived", config_key="estimate.jacobian_source"),
        Interpretation(
            "Model validity", "a model whose (6) or (7) fails gives INCONCLUSIVE",
            "Theorem 1 assumes M positive definite and Ṁ − 2C skew-symmetric; with an invalid "
            "model the conditions neither prove nor refute anything about the design."),
        Interpretation(
            "Actuator margin (52)/(53)", "τ̄_i − Σ_j |(Ĵᵀ(q_e)K_I)_ij| π_j ≥ δ_i"
            if v.actuator_margin_form == "worst_case" else "τ̄ − Ĵᵀ(q_e)K_I π ≥ δ as printed",
            "s_I can take either sign on each axis, so the largest integral torque on joint i is "
            "the absolute row sum; the printed signed form can understate it.",
            alternative="printed", config_key="verify.actuator_margin_form"),
        Interpretation(
            "Equilibrium q_e", "constants that involve q_e are evaluated at the exact rational "
            "centre of its Krawczyk enclosure",
            "q_e is known only as a ball of radius about 1e-11 rad; (28), (48) and (52) use the "
            "ball itself, the workspace suprema use its centre, and every condition must hold "
            "with a relative margin above 1e-9 to be proved, far above the effect of that "
            "radius."),
        Interpretation(
            "Simplified law (46)", "checked with the conditions of Theorem 1",
            "Remark 3 gives no conditions for (46) ('a similar result can be derived'); the "
            "certificate applies Theorem 1's conditions, which the paper proves for (20)/(21) "
            "only."),
        Interpretation(
            "V_0 of (36) in the audit", "the straight joint-space path integral from q_e",
            "V_0 is printed as line integrals in x̃ whose integrands are not gradient fields in "
            "general (the audit measures by how much), so V_0 is not a function of the state; "
            "the audit evaluates V along the segment from q_e and also the proof's own "
            "derivative, and labels both."),
        Interpretation(
            "Audit and verdict", "a CERTIFIED design whose proof the audit refutes at a "
            "re-checked state (V̇ > 0 or V ≤ 0) becomes INCONCLUSIVE",
            "The conditions are then no longer evidence of stability; structural gaps of the "
            "proof without such a state are reported and leave the verdict alone."),
        Interpretation(
            "Sch.-A and Sch.-B of Section 4", "Sch.-A is the configured RN-PID law ((46) in "
            "the paper's cases); Sch.-B is the same law with ε_I = ∞ (s_I(w) = ρ_I w)",
            "Section 4: Sch.-B is the NPID 'where ε_I = ∞, other parameters are the same as "
            "Sch.-A'."),
        Interpretation(
            "Disturbance τ_d of Section 4", "zero-order hold of a Gaussian signal (variance "
            "1 (N·m)², 1 kHz) on joint 1; a square wave starting at +1 N·m, 0.5 Hz, plus a "
            "linear chirp from 0.1 to 2 Hz over 20 s (1 N·m) on joint 2",
            "The paper gives no sample rate and no chirp parameters.",
            config_key="simulation.disturbance"),
        Interpretation(
            "LuGre friction (56)", "one bristle state per joint, driven by that joint's "
            "velocity q̇_i; σ0 h(q̇) = f_c + (f_s − f_c) exp(−(q̇/v_s)²) as printed",
            "(56) is printed for a generic joint i.", config_key="simulation.lugre"),
        Interpretation(
            "Back-calculation baseline", "ẇ = Ĵq̇ + αs(x̃) + K_t (ĴᵀK_I T_sI)⁻¹(τ_cmd − τ_app)",
            "The paper names the scheme without a formula; this form makes each joint's torque "
            "excess decay at the rate K_t through the integral action.",
            config_key="controller.back_calculation_gain"),
        Interpretation(
            "Conditional-integration baseline", "entry i of ẇ is frozen while an actuator it "
            "drives further into saturation is saturated, with a 0.1 % boundary layer",
            "A hard switch makes the loop slide along the limit (a Filippov sliding mode) and "
            "chatter; the layer keeps the right-hand side continuous."),
        Interpretation(
            "Fig. 9", "task-frame orientation offset Δθ = +10° in Ĵ",
            "The paper says 'joint angle error Δq = 10°' without a sign.",
            config_key="estimate.orientation_offset_deg"),
    ]
    if config.arm.model == "urdf":
        out.extend(_urdf_readings(config))
    return out


def _axis_name(v) -> str:
    """'x', '−z' for a coordinate axis, else the vector."""
    for k, name in enumerate("xyz"):
        if abs(abs(v[k]) - 1) < 1e-12:
            return name if v[k] > 0 else f"−{name}"
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _numbers(values, digits: int = 6) -> str:
    return "(" + ", ".join(f"{v:.{digits}g}" for v in values) + ")"


def _urdf_readings(config: Config) -> list[Interpretation]:
    """How a URDF became the planar arm the theorem is checked on, and where Ω came from."""
    chain: UrdfChain = config.arm.chain
    n = len(chain.joints)
    terms = " + ".join(f"{'−' if s < 0 else ''}q{k + 1}" for k, s in enumerate(chain.joint_signs))
    out = [
        Interpretation(
            "URDF arm", f"{chain.robot!r}: joints {', '.join(map(repr, chain.joints))} from "
            f"link {chain.base_link!r} to {chain.tip_link!r} as a planar arm with link lengths "
            f"{_numbers(chain.lengths)} m and angles θ_i = β_i + (the first i terms of "
            f"{terms}), β = {_numbers(chain.angle_offsets, 4)} rad; masses "
            f"{_numbers(chain.masses)} kg, centres of mass {_numbers(chain.com)} m along and "
            f"{_numbers(chain.com_lateral)} m across the links, inertias "
            f"{_numbers(chain.inertias)} kg·m² about them",
            "The joint axes are parallel, so the arm moves in one plane; fixed joints are "
            "merged into the links they join. M(q) and g(q) come from the <inertial> elements "
            "(each moment about the joint axis, with the parallel-axis term to the centre of "
            "mass of its link) by the same derivation as arm.model = \"planar\"; q are the "
            f"URDF's joint positions. File {Path(config.arm.urdf).name}, SHA-256 "
            f"{chain.sha256}.", config_key="arm.urdf"),
        Interpretation(
            "Task frame of the URDF arm",
            f"x = (u, v{', θ_3' if n == 3 else ''}) with the origin on the axis of joint "
            f"{chain.joints[0]!r}, u = {_axis_name(chain.u)} and v = {_axis_name(chain.v)} of "
            f"link {chain.base_link!r}; gravity {_numbers(config.arm.gravity, 4)} m/s² of "
            f"the root frame is {_numbers(chain.gravity, 4)} m/s² in (u, v)",
            f"u is the base link's x axis in the plane of motion (its y axis when the joints "
            f"turn about x) and u × v is the first joint's axis "
            f"{_axis_name(chain.axis)}, so a positive joint angle turns the arm from u "
            f"towards v; the component of gravity along the axes exerts no torque about them."
            + (" θ_3 is the angle of the last link (from joint 3 to the tip) against u."
               if n == 3 else ""), config_key="arm.base_link"),
    ]
    ws = config.workspace
    if chain.limited and tuple(ws.q_lower) == tuple(chain.q_lower) \
            and tuple(ws.q_upper) == tuple(chain.q_upper) and not ws.constraints:
        out.append(Interpretation(
            "Ω of the URDF arm", f"the box of the URDF's joint limits, q_lower = "
            f"{_numbers(chain.q_lower, 4)}, q_upper = {_numbers(chain.q_upper, 4)} rad",
            "The configuration has no [workspace]; the joint limits are the configurations "
            "the file says the arm can reach. Every supremum of the theorem is taken over "
            "them; a smaller Ω about q_e gives smaller constants.", config_key="workspace"))
    return out
