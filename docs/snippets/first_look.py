"""A first look: a robot, its kinematics and dynamics, a trajectory, one closed loop.

Run by the tests (tests/test_docs_snippets.py); shown on the front page.
"""

import deltarobot as dr

robot = dr.load_robot("rl5-1450")  # a preset, a TOML file or a dict
theta = dr.kinematics.inverse(robot, [0.1, 0.0, -0.9])  # rad, elbow-out branch
p = dr.kinematics.forward(robot, theta)  # m, back to the point
M = dr.dynamics.mass_matrix(robot, theta)  # kg m^2
traj = dr.trajectory.pick_and_place(robot, cycle_time=0.4)  # the rating cycle, Cartesian

# the controller's model believes in 0.9 kg, the plant carries 1 kg; both with the rods'
# real inertia (the preset's "lumped" rods are the thesis' approximation)
model = robot.with_payload(0.9).replace(masses={"rod_model": "exact"})
controller = dr.control.ComputedTorque(model)
res = dr.simulate(robot.with_payload(1.0), controller, traj, plant="model")
print("theta", theta, "rad; p", p, "m")
print("cart_err_max", res.metrics()["cart_err_max"], "m")

assert abs(p - [0.1, 0.0, -0.9]).max() < 1e-12  # FK(IK(p)) = p
assert res.metrics()["cart_err_max"] < 1e-4  # within the 0.1 mm precision goal
