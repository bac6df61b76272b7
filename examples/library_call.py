"""The library call: contact forces that hold a 1 kg ball between two soft fingers.

Run: python examples/library_call.py
"""

import numpy as np

from grasp_forces import Contact, Grasp, available_methods, solve

MASS, G = 1.0, 9.81  # kg, m/s²
RADIUS = 0.05  # m

grasp = Grasp(
    [
        # position in the object frame, inward normal (the direction the finger pushes)
        Contact([0, -RADIUS, 0], [0, 1, 0], mu=0.5, model="sf", torsional_mu=0.005),
        Contact([0, RADIUS, 0], [0, -1, 0], mu=0.5, model="sf", torsional_mu=0.005, f_max=30.0),
    ]
)
wrench = np.array([0, 0, MASS * G, 0, 0, 0])  # what the fingers apply to the object: −(weight)

print("force closure:", grasp.force_closure(), f"σ_min(G) = {grasp.sigma_min():.4f}")
sol = solve(grasp, wrench, method="socp", objective="min_normal")
print(sol)
print("normal forces (N):", sol.normal_forces)  # m g / (2 μ) each
print("object-frame forces (N):\n", sol.object_forces)

# Every control tick: warm-start from the previous solution where the method can use it.
for method, info in available_methods().items():
    if grasp.models <= info.models and "min_norm" in info.objectives:
        tick = solve(grasp, wrench, method=method, objective="min_norm", warm_start=sol)
        print(f"{method:>6}: {tick.status}, Σ‖x‖² = {tick.objective:.4f}, residual {tick.residual:.1e}")
