r"""The collocation engine: Problems 1 and 2 by direct transcription with CasADi and IPOPT.

The optimal control problem of the paper -- the state equation (8) with the
boundary speeds (9), the external energy (10) and the time (11) -- is
discretised in distance and solved as one nonlinear program:

* the mesh ``x_0 < ... < x_n`` is the course grid, every grid point a node (so
  that the course's data change only at nodes), graded down to 2 cm towards A
  and B (:func:`~optivelo.engines.collocation.mesh.aligned_mesh`); a coarser
  step asked for gives the graded mesh of :func:`graded_mesh` instead;
* the state at the nodes is the kinetic energy per unit mass ``e = v^2 / 2``
  (better conditioned than ``v`` where the rider starts slowly); the floor and
  :data:`~optivelo.ride.arcs.SPEED_CAP_MPS` bound the speed. The time and the
  work of each interval are explicit in ``e`` and the control, so their sums
  are the cost and the target without states of their own;
* the control is the power setting ``eta_k`` in [0, 1], constant on each interval;
* the trapezoidal rule integrates (8), (11) and (10) over each interval,

  .. math::

     m \frac{e_{k+1} - e_k}{\Delta x_k} = \eta_k \bar q_k - \bar D_k - \bar F_k
         - m g \frac{h(x_{k+1}) - h(x_k)}{\Delta x_k},
     \qquad
     \Delta t_k = \Delta x_k\, \overline{(1/v)}_k,
     \qquad
     \Delta W_k = \Delta x_k\, \eta_k \bar q_k,

  with ``Delta x_k`` the step, ``q = N(v) / v`` the propulsive force at full power (4),
  the bars the means of the values at the two nodes, and the drag
  ``D = d |u| (v - w_t)`` projected from the relative air velocity ``u`` (5a and
  the remark on Fig. 5). The weight term uses the exact rise of the profile, so
  that the split of the energy (12) in the plan's profile holds on the mesh.

Problem 1 minimises ``W(B)`` subject to ``t(B) = t_B``; Problem 2 minimises
``t(B)`` subject to ``W(B) <= E_B``. IPOPT's multiplier of that constraint is the
paper's ``lambda`` (eq. 19) or ``lambda_2 = 1 / lambda`` (eq. 26).

The power setting needs no regularisation: with a control constant on each
interval, every ``eta_k`` is fixed by the speeds at the two ends of its
interval, so on the singular (cruise) arc the control is as well determined as
the speed, which the strictly convex drag fixes; it does not chatter.

A rolling force growing with the speed, ``F = F_0(x) + F_1(x) v`` (eq. 28), enters
``\bar F_k`` as the mean of its values at the two nodes, as the drag does.

Brakes and speed limits
-----------------------
For a rider with brakes (``Rider.brake_deceleration_mps2``) each interval has a
second control, the brake setting ``beta_k`` in [0, 1], and the state equation
gains the brake force ``beta_k B_max`` on its resistance side
(``B_max = Rider.max_brake_force_n``); the brakes' work is not the rider's, so it
leaves ``W`` alone. Braking while pushing is never optimal, and braking at all
only where the ride must slow (a low ``v_B`` at the foot of a descent, a speed
limit ahead), but where neither the energy nor the time gains from the brakes
(e.g. a critical-power rider's slack energy) their setting would be free; the cost
therefore adds the brakes' work with the tiny weight :data:`_BRAKE_WEIGHT`, which
makes the clean solution the only one and moves the optimum by its square.

A speed limit ``v_max(x)`` (``Course.speed_limit_mps``, eq. 29) bounds the speed
at every node by the limit there and at the middles of the intervals either side,
so that the mean speed of an interval keeps below the limit at its middle.

The plan's phases gain "brake" (coasting with the brakes on) and "limit" (at the
limit, held by the power or the brakes); the program brakes at ``B_max`` where
the solution does, and elsewhere follows the law that holds the plan's speed
(:func:`_program`), so that it never pushes and brakes at once. At the limit that
law pushes or brakes, whichever the holding force needs: where a descent eases
under the limit the brake setting of the solution fades below the tolerance that
labels an interval braking, and a law that could only push would let the rider
run away (0.2 N over 85 m is 0.01 m/s). The mesh is graded from the first solve
towards the ends of the limit's steep ramps (:func:`_limit_ramp_ends`), where
the rider brakes onto it.

One refinement, then the plan
-----------------------------
The program is built from whole vectors (one expression per operation, not per
interval) and solved once on the course grid from a guess that nearly meets the
state equation (the target's average speed, within reach of full power from A,
:func:`~optivelo.engines.bounds.full_power_sweep`). It is then solved once more,
warm, on the mesh refined where the first solution shows it is needed
(:func:`~optivelo.engines.collocation.mesh.refined_mesh`): graded down to 0.2 m
(``CollocationOptions.switch_first_step_m``)
around each switching point, located inside its interval from the interval's
mixed control; split where the trapezoidal rule misses the exact ride of the
program's own control (full power, coasting, full braking: two Runge-Kutta steps
per interval, all at once); split where the law that holds a cruise's speed would
leave [0, 1] inside an interval (a pitch of a real course). The re-simulation
then rides the program that was optimised; the tolerances stay. Should it still
disagree, the mesh is repaired where it does (:func:`~optivelo.engines.collocation.mesh.repaired_mesh`)
and solved again, up to :data:`MESH_REPAIRS` times. For a critical-power rider the
plan of the first solve is checked first, and returned where it passes: the
refined solve then moves the time by far less than the tolerances, for as many
IPOPT iterations again.

The critical-power rider
------------------------
With ``Rider.critical_power_w`` (``CP``) and ``Rider.w_prime_j`` (``W'_0``) the
program has a fourth state, the balance ``b = W'_bal / W'_0`` at the nodes, and
the power of each interval is split into its parts above and below ``CP``,

.. math::

   \eta_k \bar N_k - CP = CP\,(a_k - c_k), \qquad a_k, c_k \ge 0,

so that Skiba's equation (Skiba et al. 2015; MODEL.md section 5), integrated
exactly over each interval at its constant power -- as the re-simulation
integrates it for the program's power -- is smooth in the variables:

.. math::

   b_{k+1} = 1 - (1 - b_k)\, e^{-\kappa c_k \Delta t_k} - \kappa a_k \Delta t_k,
   \qquad \kappa = \frac{CP}{W'_0}, \qquad 0 \le b \le 1, \quad b(A) = W'(A) / W'_0,

(a linear fall above ``CP``, an exponential recovery below it), so that the
balance of the program and of the re-simulation agree to the time of the
intervals, and the default grid passes the check at ``-W_PRIME_RTOL W'_0 = -1e-4 W'_0``.

Neither a smoothed ``max(P - CP, 0)`` nor a complementarity constraint
``a_k c_k = 0`` is needed. For a given power an overlap ``o = min(a_k, c_k) > 0``
only lowers the balance at the end of the interval, and a higher balance never
hurts later (solutions of the scalar equation do not cross), so the optimum has no
overlap wherever the balance constrains the ride, and the lifting is exact there.
Where the balance is slack up to B an overlap costs nothing and may remain, which
would understate the balance; the plan's ``w_prime_balance_j`` is therefore
Skiba's equation integrated exactly for the plan's power
(:meth:`~optivelo.model.rider.Rider.w_prime_balance`), not ``b``. ``min-time`` then
minimises ``t(B)`` subject to ``b >= 0`` (and ``W(B) <= E_B`` if an energy is given,
as a budget); ``min-energy`` minimises ``W(B)`` for ``t(B) = t_B`` and ``b >= 0``.
With ``Objective.free_end_speed`` the speed at B is free, as in a time trial.
"""

from optivelo.engines.collocation.mesh import graded_mesh
from optivelo.engines.collocation.options import (
    ENERGY_RTOL,
    MESH_REPAIRS,
    SPEED_TOLERANCE_MPS,
    TIME_RTOL,
    W_PRIME_MAX_STEP_M,
    W_PRIME_RTOL,
    CollocationOptions,
)
from optivelo.engines.collocation.solve import solve_collocation

__all__ = [
    "ENERGY_RTOL",
    "MESH_REPAIRS",
    "SPEED_TOLERANCE_MPS",
    "TIME_RTOL",
    "W_PRIME_MAX_STEP_M",
    "W_PRIME_RTOL",
    "CollocationOptions",
    "graded_mesh",
    "solve_collocation",
]
