"""mode_manager: the controller node that walks at the operator's commanded speeds.

A ``ControllerNode`` (stamp echo, re-sends, failures: ``nodes.controller_node``) that
composes the library's controllers the way ros2_control's controller manager hosts
its controllers: one node owns ``/effort_command``, the active controller computes each
reply, and a switch (``control.modes.ModeMachine``) deactivates one and activates the
next within the same control period, on the state where it takes effect. The
alternative, a manager that reconfigures the separate ``uvg_controller`` over a
parameter service, would change a* some periods after the heelstrike (the service is
asynchronous to the loop) and would need two publishers of ``/effort_command`` for a
controller switch; here a switch is one assignment between two replies.

* ``/walk_command`` (``WalkCommand``, latched): a speed (m/s) or stop. A speed outside
  the design's stable band (``gait.speed_table``, made from the design and kept in its
  cache) is refused at once with the reason; any other waits for the next heelstrike
  (``ModeMachine.command``), the latest replacing an earlier one.
* A heelstrike is the first state whose stance leg differs from the one before; the
  step's mean speed (hip advance over its period) goes to ``ModeMachine.heelstrike``.
  A speed change moves a* towards the new speed's a* by at most ``ramp_deg_per_step``
  per step (``gait.commands.ramp``, as ``uvg-ros walk --command``), one a* per step.
* ``/mode_change`` (``ModeChange``, latched): one message as the run starts (the mode
  it starts in; ``previous_mode`` empty) and one per decision: switch, speed change or
  refusal.

Modes without a controller in this stack (standing, initiation, stopping: the run
starts on UVG's cycle) are refused with their reason: a stop command keeps the biped
walking, and the refusal says why. The UVG law of each a* is built once (a first build
generates and compiles C; the launcher builds a schedule's laws before the run), in a
thread started when a command is accepted, so the control loop does not wait on it
unless the heelstrike comes first.
"""

from __future__ import annotations

import math
import threading

import numpy as np
from uvg_ros_msgs.msg import ModeChange, WalkCommand

from uvg_ros.control.modes import STEADY, WALKING, ModeMachine, Phase, Refusal, Switch, WalkRequest
from uvg_ros.control.uvg import UvgController, UvgLaw, uvg_settings_from
from uvg_ros.errors import UvgError
from uvg_ros.gait.commands import ramp, ramp_length
from uvg_ros.gait.passive import passive_model
from uvg_ros.gait.speed_table import speed_table
from uvg_ros.model.equations import BipedModel
from uvg_ros.ros import topics
from uvg_ros.ros.graph.sim_start import check_a_star
from uvg_ros.ros.node_params import MODE_MANAGER
from uvg_ros.ros.nodes import process
from uvg_ros.ros.nodes.common import from_time, publisher, qos, set_time
from uvg_ros.ros.nodes.controller_node import ControllerNode
from uvg_ros.sim.controller import State

#: The controller the walking mode activates (``control.modes.CONTROLLER_OF``).
UVG = "uvg"


class LawShelf:
    """UVG controllers by a* (rad), each built once; ``prepare`` builds missing ones in
    a background thread, ``get`` waits for it if it must."""

    def __init__(self, model: BipedModel, settings):
        self.reference = passive_model(model.params)
        self.settings = settings
        self.laws: dict[float, UvgController] = {}
        self.lock = threading.Lock()
        self.worker: threading.Thread | None = None

    @staticmethod
    def key(a_star: float) -> float:
        return round(float(a_star), 12)

    def _build(self, a_stars):
        for a_star in a_stars:
            with self.lock:
                if self.key(a_star) in self.laws:
                    continue
            law = UvgController(UvgLaw(self.reference, self.key(a_star), self.settings))
            with self.lock:
                self.laws[self.key(a_star)] = law

    def prepare(self, a_stars):
        """Build the laws of ``a_stars`` in the background (after any build under way)."""
        previous = self.worker

        def work():
            if previous is not None:
                previous.join()
            self._build(a_stars)

        self.worker = threading.Thread(target=work, name="uvg-laws", daemon=True)
        self.worker.start()

    def get(self, a_star: float) -> UvgController:
        with self.lock:
            law = self.laws.get(self.key(a_star))
        if law is not None:
            return law
        if self.worker is not None:
            self.worker.join()
        self._build([a_star])
        return self.laws[self.key(a_star)]


class ModeManagerNode(ControllerNode):
    NAME, LABEL, PARAMS = "mode_manager", "modes", MODE_MANAGER

    def build(self, values):
        check_a_star(values["a_star_deg"], f"{self.NAME}: ")
        model = BipedModel(self.load_biped(values))
        settings = uvg_settings_from(values)
        self.table = speed_table(model, settings)
        self.ramp_deg = values["ramp_deg_per_step"]
        self.a_star = math.radians(values["a_star_deg"])
        start_speed = values["start_speed"] or self.table.speed_for(self.a_star)
        # The run starts on UVG's cycle at a*: walking, its phase steady.
        self.machine = ModeMachine(self.table.band, settle_tolerance=values["settle_tolerance"],
                                   mode=WALKING, target_speed=start_speed,
                                   phases=[Phase(STEADY, 0.0, 0, start_speed)])
        self.laws = LawShelf(model, settings)
        self.active = self.laws.get(self.a_star)
        self.plan: list[float] = []      # the a* of the coming steps of a ramp
        self.steps_done = 0
        self.stance: int | None = None   # the stance leg of the last state
        self.step_start: tuple[float, float] | None = None  # (t, hip x) at the step's start
        self.pub_mode = publisher(self, ModeChange, topics.MODE_CHANGE)
        self.create_subscription(WalkCommand, topics.WALK_COMMAND.name, self.on_walk_command,
                                 qos(topics.WALK_COMMAND))
        self.get_logger().info(
            f"walking under UVG at {start_speed:.3f} m/s (a* {values['a_star_deg']:g} deg) "
            f"for {model.params.name}; speed band {self.table.describe_band()}")
        self.publish_mode("", WALKING, 0.0, (), (UVG,), start_speed, self.a_star, False,
                          f"starting on UVG's cycle at {start_speed:.3f} m/s")
        return model, self.active  # ``torques`` below chooses the law per state

    # ------------------------------------------------------------------ operator side
    def on_walk_command(self, msg: WalkCommand):
        time_s = from_time(msg.header.stamp) * 1e-9
        if msg.stop:
            request = WalkRequest(time_s, None)
            # no stopping controller in this stack: refused, the walk goes on
            self.publish_refusal(Refusal(time_s, request, "stopping is not available: the "
                                         "run started on UVG's cycle and has no stopping "
                                         f"controller; still walking at "
                                         f"{self.machine.target_speed:.3f} m/s"))
            return
        speed = float(msg.speed)
        if not (math.isfinite(speed) and speed > 0):
            self.publish_refusal(Refusal(time_s, WalkRequest(time_s, speed),
                                         f"speed {speed!r} m/s is not a positive number; "
                                         f"still walking at {self.machine.target_speed:.3f} "
                                         "m/s"))
            return
        outcome = self.machine.command(WalkRequest(time_s, speed), self.steps_done)
        if isinstance(outcome, Refusal):
            self.publish_refusal(outcome)
            return
        self.get_logger().info(f"{speed:g} m/s commanded at {time_s:.3f} s: from the next "
                               "heelstrike on")
        # the laws of its ramp, from where the last accepted ramp ends
        start = self.plan[-1] if self.plan else self.a_star
        if speed != self.machine.target_speed or self.plan:
            target = self.table.a_star_for(speed)
            self.laws.prepare(ramp(start, target,
                                   ramp_length(start, target, 1, self.ramp_deg)))

    def publish_refusal(self, refusal: Refusal):
        self.get_logger().warning(f"refused {refusal.request}: {refusal.reason}")
        mode = self.machine.mode
        self.publish_mode(mode, mode, refusal.time_s, (), (), self.machine.target_speed,
                          self.a_star, True, refusal.reason)

    def publish_mode(self, previous: str, mode: str, time_s: float, deactivate, activate,
                     target_speed: float, a_star: float, refused: bool, reason: str):
        msg = ModeChange(previous_mode=previous, mode=mode, deactivate=list(deactivate),
                         activate=list(activate), target_speed=float(target_speed),
                         a_star=float(a_star), step_index=int(self.steps_done),
                         refused=bool(refused), reason=reason)
        set_time(msg.header.stamp, round(time_s * 1e9))
        self.pub_mode.publish(msg)

    # ------------------------------------------------------------------ gait side
    def torques(self, state: State) -> np.ndarray:
        """The active law's torques for ``state``; on the first state of a step, the
        heelstrike's decision first (a switch acts on this very state)."""
        if self.stance is not None and state.stance != self.stance:
            self.heelstrike(state)
        if self.step_start is None or state.stance != self.stance:
            self.step_start = (float(state.t), float(state.q[0]))
        self.stance = state.stance
        tau = np.asarray(self.active.torques(state), float)
        if tau.shape != (4,) or not np.all(np.isfinite(tau)):
            raise UvgError(f"{self.LABEL}: UVG at a* {math.degrees(self.a_star):.4f} deg "
                           f"returned {tau!r}")
        return tau

    def heelstrike(self, state: State):
        assert self.step_start is not None
        t0, x0 = self.step_start
        period = float(state.t) - t0
        speed = (float(state.q[0]) - x0) / period if period > 0 else 0.0
        step = self.steps_done
        self.steps_done += 1
        switch = self.machine.heelstrike(float(state.t), step, speed)
        if isinstance(switch, Switch) and switch.to_mode == WALKING:
            target = self.table.a_star_for(switch.target_speed)
            self.plan = ramp(self.a_star, target,
                             ramp_length(self.a_star, target, 1, self.ramp_deg))
        if self.plan:
            self.a_star = self.plan.pop(0)
            self.active = self.laws.get(self.a_star)
        if switch is not None:
            self.publish_mode(switch.from_mode, switch.to_mode, switch.time_s,
                              switch.deactivate, switch.activate, switch.target_speed,
                              self.table.a_star_for(switch.target_speed), False,
                              switch.reason)
            self.get_logger().info(f"step {self.steps_done}: {switch.reason}; a* "
                                   f"{math.degrees(self.a_star):.4f} deg")

    def diagnostics(self, error, solve_time):
        return {"solve_time": float(solve_time), "success": error is None,
                "solver_status": "closed_form" if error is None else str(error)}

    def summary(self) -> str:
        phases = ", ".join(f"{p.name} {p.start_s:.2f}-" + (f"{p.end_s:.2f}" if p.end_s
                                                            is not None else "")
                           for p in self.machine.phases)
        return f"{self.steps_done} steps, phases: {phases}"


def main(args=None) -> int:
    return process.run(ModeManagerNode, ModeManagerNode.NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
