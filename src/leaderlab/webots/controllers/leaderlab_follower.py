"""leaderlab follower: one robot running the paper's consensus protocol u_i = -(L x)_i itself.

Written by ``leaderlab webots`` for wheels mode (and for saturated mode with ``moved_by =
"followers"``); reads ``scenario.json`` (its Laplacian row, the mode, the robot constants).
Every step it reads its own pose and each neighbour's, one ``getPose`` each (its controlled
point, and in wheels mode its heading), computes u_i and then, by ``mode``:

- ``wheels``: drives the point ``offset`` metres ahead of its axle with ``u_i`` as leaderlab's
  ``epuck2`` model does: ``v = cos(th) u_x + sin(th) u_y``, ``w = (-sin(th) u_x + cos(th) u_y) /
  offset``, wheel speeds ``(v -+ w axle / 2) / wheel_radius`` scaled by one common factor so that
  neither exceeds ``wheel_max``, sent to the wheel motors in velocity control. ``wheel_radius``
  and ``axle`` are E-puck.proto's (0.02 m wheels, 0.052 m axle), the robot Webots simulates.
  Webots' physics (or its 2-D kinematics, if the world sets ``kinematic TRUE``) moves the robot.
- ``saturated``: caps ``u_i`` at ``v_max`` (0.154 m/s) and moves itself to ``x_i + dt u_i`` by
  setting its own ``translation`` (a kinematic robot, headings fixed): leaderlab's
  ``saturated`` model. The inspector can do this for every follower at once instead (the
  default, and the paper's design: ``moved_by = "inspector"``).

Why the Supervisor API and not an Emitter/Receiver broadcast: Webots' Emitter "will need at
least one basic time step to send the packet" (docs/reference/emitter.md, wb_emitter_send), so
positions broadcast after a step reach the followers one step late, and the protocol becomes
x(t + dt) = x(t) - dt L x(t - dt): a different system, unstable once dt * lambda_max(L_FF) >= 1
(z^2 - z + dt lambda = 0 has |z| = sqrt(dt lambda) when complex), which holds for 19 of the
paper's networks with seeds 0..39 and one k-means leader (dt lambda_max from 0.82 to 1.23).
Supervisor reads return the state of the current step, and set operations are "executed only
once all set operations are received, just before advancing the simulation time"
(docs/reference/supervisor.md, wb_supervisor_field_set_*), so every follower sees the same
x(t), as in the model. The cost: one request per robot in the row per step.
"""

import leaderlab_common as common


class Follower:
    """The protocol of one follower; ``update`` runs once per simulation step."""

    def __init__(self, robot, scenario):
        self.robot = robot
        self.index = common.agent_index(robot.getName())
        row = scenario["rows"].get(str(self.index))
        if row is None:
            raise ValueError(f"{robot.getName()} is not a follower in the scenario")
        self.values = [float(v) for v in row["values"]]
        # A formation's (L d)_i: the protocol on x - d is the row sums less this constant.
        self.bias = tuple(float(v) for v in row.get("bias", (0.0, 0.0)))
        self.biased = "bias" in row
        self.me = robot.getSelf()
        # Neighbours' nodes, in the row's column order (the order of leaderlab's sums); None
        # marks the diagonal term, the robot itself.
        self.nodes = [None if j == self.index else robot.getFromDef(common.def_name(j))
                      for j in row["columns"]]
        if any(n is None for n, j in zip(self.nodes, row["columns"]) if j != self.index):
            raise ValueError(f"{robot.getName()}: a neighbour's DEF is missing from the world")
        self.mode = scenario["mode"]
        rb = scenario["robot"]
        self.offset = float(rb["point_offset"])
        self.dt = robot.getBasicTimeStep() / 1000.0
        if self.mode == "wheels":
            self.radius = float(rb["wheel_radius"])
            self.half_axle = 0.5 * float(rb["axle"])
            self.wheel_max = float(rb["wheel_max"])
            self.left = robot.getDevice(common.LEFT_MOTOR)
            self.right = robot.getDevice(common.RIGHT_MOTOR)
            # Velocity control: position INFINITY, then the velocity (docs/reference/motor.md).
            for m in (self.left, self.right):
                m.setPosition(float("inf"))
                m.setVelocity(0.0)
        elif self.mode == "saturated":
            self.v_max = float(rb["v_max"])
            self.cap = rb["cap"]
            self.translation = self.me.getField("translation")
            self.z = self.translation.getSFVec3f()[2]
        else:
            raise ValueError(f"unknown mode {self.mode!r}")

    def update(self):
        pose = self.me.getPose()
        x, y = common.pose_point(pose, self.offset)
        points = [(x, y) if node is None else common.pose_point(node.getPose(), self.offset)
                  for node in self.nodes]
        s0, s1 = common.row_sums(self.values, points)
        if self.biased:
            s0, s1 = s0 - self.bias[0], s1 - self.bias[1]
        if self.mode == "wheels":
            self._drive(common.pose_heading(pose), s0, s1)
        else:
            nx, ny = common.capped_step(x, y, s0, s1, self.dt, self.v_max, self.cap)
            self.translation.setSFVec3f([nx, ny, self.z])

    def _drive(self, heading, s0, s1):
        c, s = heading
        v = -(c * s0 + s * s1)
        om = (s * s0 - c * s1) / self.offset
        wl = (v - om * self.half_axle) / self.radius
        wr = (v + om * self.half_axle) / self.radius
        m = max(abs(wl), abs(wr))
        if m > self.wheel_max:
            f = self.wheel_max / m
            wl *= f
            wr *= f
        # wheel_max / m * m can round one unit above wheel_max; Webots would clip it with a
        # warning, so clip here.
        wm = self.wheel_max
        self.left.setVelocity(min(max(wl, -wm), wm))
        self.right.setVelocity(min(max(wr, -wm), wm))


def main():
    from controller import Supervisor

    robot = Supervisor()
    follower = Follower(robot, common.load_scenario())
    period = int(robot.getBasicTimeStep())
    # The first command goes out after the first step, when the inspector starts counting
    # (see leaderlab_inspector).
    while robot.step(period) != -1:
        follower.update()


if __name__ == "__main__":
    main()
