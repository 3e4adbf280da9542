"""The wbc service: a whole-body QP (pinocchio + proxsuite) turning a Plan into joint commands.

``core.WbcCore`` is the pure core (``step(state, plan, plan_received_t_s) -> WbcOutput``); the
Zenoh adapter is ``node``. Modules: ``config`` (gains, weights, limits), ``model`` (pinocchio
kinematics and dynamics), ``reference`` (the plan row of a tick), ``tasks`` (PD + feed-forward
accelerations), ``qp`` (constraints, formulations, proxsuite), ``safety`` (stale plan, failed
QP), ``hold`` (the fallback stand plan).
"""
