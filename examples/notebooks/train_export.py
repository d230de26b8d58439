# %% [markdown]
# # Train the network, then take it out of Python
#
# Run the paper's scenario (the network learns online), export the trained network as a
# MATLAB FIS file and the whole controller as C, compile the C and check it against Python.

# %%
import shutil
import subprocess

import matplotlib.pyplot as plt
import numpy as np

import abslab
from abslab.interop.export import export, import_network
from abslab.reporting.plotting import plot_network

run = abslab.run_scenario(abslab.get_scenario("paper"))
run.save("trained-run")
fig = plot_network(run)
plt.show()

# %% [markdown]
# The trained network as a FIS (inputs in physical units; see the export guide), and read
# back:

# %%
fis = export("trained-run", "fis", "exported")[0]
print(fis.read_text()[:900])
net = import_network(fis)
print("round trip exact:", np.array_equal(net.theta, [run[f"ctrl.{n}"][-1]
                                                     for n in net.layout.names()]))

# %% [markdown]
# The controller as C99, compiled and driven with the recorded measurements of the run
# (the scenario's controller, learning from its start):

# %%
files = export("paper", "c", "exported/c")
print([p.name for p in files])
cc = shutil.which("cc")
if cc:
    subprocess.run([cc, "-std=c99", "-O2", "-o", "exported/c/demo", "exported/c/main.c",
                    "exported/c/abslab_paper.c", "-lm"], check=True)
    data = "\n".join(f"{a!r} {b!r}" for a, b in zip(run["slip_ref"].tolist(),
                                                     run["slip_meas"].tolist(), strict=True))
    out = subprocess.run(["exported/c/demo"], input=data, capture_output=True, text=True,
                         check=True).stdout
    c_cmd = np.array(out.split(), dtype=float)
    print("C commands equal Python's bit for bit:", np.array_equal(c_cmd, run["command"]))
