# Reference measurement for docs/performance.md (not run by CI): PennyLane default.mixed on
# the noisy Q-policy circuit of benches/circuits.rs (noisy_q4_*), one thread, batch 1.
#   python3 -m venv /tmp/pl && /tmp/pl/bin/pip install pennylane==0.45.1
#   /tmp/pl/bin/python crates/qsim/benches/pennylane_noisy.py
import os, time
for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[k] = "1"
import pennylane as qml
from pennylane import numpy as np

q, d, p = 4, 16, 0.01
dev = qml.device("default.mixed", wires=q)

def noise(wires):
    for w in wires:
        qml.DepolarizingChannel(p, wires=w)

@qml.qnode(dev, diff_method="backprop", interface="autograd")
def circuit(params, x):
    k = 0
    for r in range(d // q):
        for w in range(q):
            qml.RY(np.pi * x[r * q + w], wires=w); noise([w])
        for w in range(q):
            qml.U3(params[k], params[k + 1], params[k + 2], wires=w); noise([w]); k += 3
        for w in range(q):
            t = (w + 1) % q
            qml.ctrl(qml.U3, control=w)(params[k], params[k + 1], params[k + 2], wires=t)
            noise([w, t]); k += 3
    return [qml.expval(qml.PauliZ(w)) for w in range(q)]

params = np.array([0.1 + 0.013 * i for i in range(4 * 24)], requires_grad=True)
x = np.array([((i * 37) % 101) / 50.0 - 1.0 for i in range(d)], requires_grad=False)
c = np.array([0.25] * q)
loss = lambda pr: np.sum(c * np.stack(circuit(pr, x)))
grad = qml.grad(loss)

def best(f, n=5):
    f()
    ts = []
    for _ in range(n):
        t = time.perf_counter(); f(); ts.append(time.perf_counter() - t)
    return min(ts)

print("pennylane", qml.__version__)
print("forward ms/sample", 1e3 * best(lambda: circuit(params, x)))
print("forward+backprop ms/sample", 1e3 * best(lambda: grad(params)))
