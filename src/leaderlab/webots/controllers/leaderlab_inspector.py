"""leaderlab inspector: the paper's inspector (its Appendix), a supervisor robot that after every
simulation step "obtained the other agents' coordinates, calculated the distance from the limit
state, compared it with the fixed error and decided if simulation required continuation. If so,
the inspector recalculated the speeds of all agents, sent them back".

Every step it reads every agent's pose once (``getPose``: one request per agent), checks
Definition 1's per-axis test (the 2-norm over the followers of the deviation from the limit
along x, and along y, each at most ``error``) and stops the run when it holds or when
``max_steps`` steps have passed. With ``moved_by = "inspector"`` (saturated mode's default) it
also computes every follower's move, ``x_i + dt u_i`` with ``u_i = -(L x)_i`` capped at
``v_max`` (leaderlab's ``saturated`` model, the same floating-point operations), and applies it
by setting the follower's ``translation``: set operations are queued and sent with the next step,
not round trips (docs/reference/supervisor.md), so a step costs one request per agent and no
follower runs a controller. It also reports how far any leader drifted from where it started.

Steps are counted from the first command. Controllers start before the first step, and the
inspector (and the followers, in their own mode) send their first command after it: the
inspector's n-th step shows the state after n - 1 steps of the protocol, which is what
leaderlab's step count means. ``result.json`` gives both: ``steps`` and ``time`` (protocol steps
and seconds) and ``webots_time`` (Webots' clock).

When done it writes ``result.json`` beside ``scenario.json`` and pauses the simulation
(``simulationSetMode(SIMULATION_MODE_PAUSE)``), or, if the environment variable
``LEADERLAB_QUIT`` is 1, quits Webots with status 0 when converged and 1 when not
(``simulationQuit``), for batch runs. ``LEADERLAB_RUN``, if set, is copied into ``result.json``
as ``run``, so that ``leaderlab webots run`` knows the file is this run's.
"""

import json
import math
import os

import leaderlab_common as common


class Inspector:
    def __init__(self, robot, scenario):
        self.robot = robot
        self.scenario = scenario
        n = int(scenario["n"])
        self.nodes = [robot.getFromDef(common.def_name(i)) for i in range(n)]
        if any(node is None for node in self.nodes):
            raise ValueError("an agent's DEF is missing from the world")
        self.followers = list(scenario["followers"])
        self.leaders = list(scenario["leaders"])
        self.target = [tuple(p) for p in scenario["limit_state"]]
        rb = scenario["robot"]
        self.offset = float(rb["point_offset"])
        self.error = float(scenario["error"])
        self.max_steps = int(scenario["max_steps"])
        self.dt = robot.getBasicTimeStep() / 1000.0
        if abs(self.dt - float(scenario["dt"])) > 1e-12:
            print(f"leaderlab: warning: basicTimeStep is {self.dt * 1000:g} ms, the scenario's "
                  f"predictions are for {float(scenario['dt']) * 1000:g} ms")
        self.moves = scenario["moved_by"] == "inspector"
        if self.moves:
            self.v_max = float(rb["v_max"])
            self.cap = rb["cap"]
            self.rows = [([int(j) for j in scenario["rows"][str(i)]["columns"]],
                          [float(v) for v in scenario["rows"][str(i)]["values"]])
                         for i in self.followers]
            # A formation's (L d)_i per follower (None without one): see leaderlab_follower.
            self.bias = [tuple(float(v) for v in scenario["rows"][str(i)]["bias"])
                         if "bias" in scenario["rows"][str(i)] else None for i in self.followers]
            self.fields = [self.nodes[i].getField("translation") for i in self.followers]
            self.z = [f.getSFVec3f()[2] for f in self.fields]
        self.report_every = max(1, int(round(float(scenario.get("report_every", 1.0)) / self.dt)))
        self.drift_warning = float(scenario.get("drift_warning", 1e-6))
        self.calls = 0
        self.last = None
        self.home = None
        self.max_speed = 0.0
        self.leader_drift = 0.0
        self.result = None

    def update(self):
        """Check the state of this step (and queue the moves of the next); True once the run is
        over (``self.result`` is set)."""
        self.calls += 1
        steps = self.calls - 1
        pts = [common.pose_point(node.getPose(), self.offset) for node in self.nodes]
        sq0 = 0.0
        sq1 = 0.0
        for i, (tx, ty) in zip(self.followers, self.target):
            e0 = pts[i][0] - tx
            e1 = pts[i][1] - ty
            sq0 += e0 * e0
            sq1 += e1 * e1
        if self.last is not None:
            for i in self.followers:
                d = math.hypot(pts[i][0] - self.last[i][0], pts[i][1] - self.last[i][1]) / self.dt
                if d > self.max_speed:
                    self.max_speed = d
        else:
            self.home = {i: pts[i] for i in self.leaders}
        self._watch_leaders(pts)
        self.last = pts
        err = (math.sqrt(sq0), math.sqrt(sq1))
        met = not (err[0] > self.error) and not (err[1] > self.error)
        if steps and steps % self.report_every == 0:
            print(f"leaderlab: t = {steps * self.dt:.3f} s, error x {err[0]:.3e} m, y {err[1]:.3e} m")
        if met or steps >= self.max_steps:
            self.result = self._result(met, steps, err)
            return True
        if self.moves:
            for i, (columns, values), field, z, b in zip(self.followers, self.rows, self.fields, self.z,
                                                         self.bias):
                s0, s1 = common.row_sums(values, [pts[j] for j in columns])
                if b is not None:
                    s0, s1 = s0 - b[0], s1 - b[1]
                x, y = common.capped_step(pts[i][0], pts[i][1], s0, s1, self.dt, self.v_max, self.cap)
                field.setSFVec3f([x, y, z])
        return False

    def _watch_leaders(self, pts):
        for i, (hx, hy) in self.home.items():
            d = math.hypot(pts[i][0] - hx, pts[i][1] - hy)
            if d > self.leader_drift:
                if self.leader_drift <= self.drift_warning < d:
                    print(f"leaderlab: leader {i} drifted {d:.3g} m at t = "
                          f"{self.robot.getTime():.3f} s (the model keeps leaders fixed)")
                self.leader_drift = d

    def _result(self, met, steps, err):
        predicted = self.scenario.get("predicted", {})
        return {
            "converged": bool(met),
            "time": steps * self.dt if met else None,
            "steps": steps,
            "webots_time": self.robot.getTime(),
            "error": list(err),
            "error_bound": self.error,
            "criterion": "per_axis",
            "max_speed": self.max_speed,
            "leader_drift": self.leader_drift,
            "reason": None if met else f"max_steps ({self.max_steps}) reached",
            "mode": self.scenario["mode"],
            "bodies": self.scenario["bodies"],
            "moved_by": self.scenario["moved_by"],
            "leaders": self.leaders,
            "run": os.environ.get("LEADERLAB_RUN"),
            "predicted": predicted,
            "difference_steps": {m: (steps - p["steps"]) if met and p.get("converged") else None
                                 for m, p in predicted.items()},
        }


def write_result(result, path=None):
    """Write ``result.json`` beside the scenario, atomically (a reader never sees half a file)."""
    path = path or os.path.join(os.path.dirname(os.path.abspath(common.scenario_path())),
                                "result.json")
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(result, f, indent=2)
        f.write("\n")
    os.replace(tmp, path)
    return path


def main():
    from controller import Supervisor

    robot = Supervisor()
    inspector = Inspector(robot, common.load_scenario())
    period = int(robot.getBasicTimeStep())
    while robot.step(period) != -1:
        if inspector.update():
            break
    if inspector.result is None:
        return  # Webots ended the run first (window closed, world reloaded)
    path = write_result(inspector.result)
    r = inspector.result
    state = f"converged in {r['time']:.3f} s ({r['steps']} steps)" if r["converged"] else r["reason"]
    print(f"leaderlab: {state}; wrote {path}")
    for model, p in r["predicted"].items():
        if p.get("converged"):
            print(f"leaderlab:   leaderlab {model}: {p['time']:.3f} s ({p['steps']} steps)")
    if os.environ.get("LEADERLAB_QUIT") == "1":
        robot.simulationQuit(0 if r["converged"] else 1)
    else:
        robot.simulationSetMode(Supervisor.SIMULATION_MODE_PAUSE)


if __name__ == "__main__":
    main()
