import numpy as np, time
from triadcal.formats.stream_clock import recover_clock
rng = np.random.default_rng(1)
def lose(k, frac):
    keep = rng.random(k.size) >= frac; keep[0] = True; return k[keep]
def report(name, t, true_inst, true_index):
    t0 = time.perf_counter(); c = recover_clock(t); dt = time.perf_counter()-t0
    inst = c.instants(t)
    err = inst - true_inst
    idx_ok = np.array_equal(c.index - c.index[0], true_index - true_index[0])
    print(f"{name:28s} {c.describe()}; idx ok {idx_ok}; instant err rms {1e6*np.sqrt(np.mean((err-err.mean())**2)):.3f} us max {1e6*np.max(np.abs(err-err.mean())):.3f}; T err {(c.period_s/ (true_inst[-1]-true_inst[0])*(true_index[-1]-true_index[0]) -1)*1e6:.2f} ppm; {dt*1e3:.0f} ms")
T=1e-3; k=np.arange(60000)
report("exact 1kHz", k*T, k*T, k)
kk = lose(k, 0.005); tr = kk*T
report("joints 50us + 0.5% lost", tr + rng.normal(0, 50e-6, kk.size), tr, kk)
report("joints 100us", k*T + rng.normal(0, 100e-6, k.size), k*T, k)
T=2e-3; k=np.arange(30000); kk = lose(k, 0.005); tr = kk*T*(1+100e-6)
lat = 5e-3 + np.abs(rng.normal(0, 0.5e-3, kk.size))
arr = np.maximum.accumulate(tr + lat) + np.arange(kk.size)*1e-9
report("triad 5ms+0.5ms,0.5%,100ppm", arr, tr, kk)
lat = 5e-3 + np.abs(rng.normal(0, 1e-3, kk.size))
arr = np.maximum.accumulate(tr + lat) + np.arange(kk.size)*1e-9
report("triad 1ms jitter", arr, tr, kk)
# BLE batching: device 100 Hz, packets each 10-40 ms carrying the samples so far
T=0.01; k=np.arange(20000); kk=lose(k,0.002); tr=kk*T
arrivals=[]; tnext=0.0; i=0
pk = np.cumsum(rng.uniform(0.005,0.04,size=40000))
j = np.searchsorted(pk, tr)  # each sample arrives with the first packet after it
arr = pk[j] + np.arange(kk.size)*1e-5*0  # same stamp for a batch
arr = arr + (np.arange(kk.size) - np.searchsorted(j, j))*0.6e-3  # 0.6 ms between messages of a batch
report("BLE batches", arr, tr, kk)
# irregular
st = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 30000))
report("irregular", st, st, np.arange(st.size))
