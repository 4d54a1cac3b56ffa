import sympy as sp
t=sp.symbols('t')
f={'EXP2':(1-sp.cos(t))/t**2,'EXP3':(t-sp.sin(t))/t**3,
 'T1':(4-4*sp.cos(t)-t*sp.sin(t))/(2*t**2),'T2':(4*t-5*sp.sin(t)+t*sp.cos(t))/(2*t**3),'T3':(2-2*sp.cos(t)-t*sp.sin(t))/(2*t**4),'T4':(2*t-3*sp.sin(t)+t*sp.cos(t))/(2*t**5),
 'VINV':(1-(t/2)*sp.cot(t/2))/t**2}
N=26
for k,e in list(f.items()):
    s=sp.series(e,t,0,N).removeO()
    print(f"_{k} = (" + ", ".join(repr(float(s.coeff(t,2*i))) for i in range(N//2)) + ")")
    if k.startswith('T'):
        h=sp.series(sp.diff(e,t)/t,t,0,N).removeO()
        print(f"_D{k} = (" + ", ".join(repr(float(h.coeff(t,2*i))) for i in range(N//2)) + ")")


# --- rod first-moment functions (softrigid.se3.rod)
e3 = (t - sp.sin(t)) / t**3
e4 = (t**2 / 2 - 1 + sp.cos(t)) / t**4
rod = {"E3": e3, "E4": e4}
rod["D1E3"] = sp.diff(e3, t) / t
rod["D2E3"] = sp.diff(rod["D1E3"], t) / t
rod["D1E4"] = sp.diff(e4, t) / t
rod["D2E4"] = sp.diff(rod["D1E4"], t) / t
N = 44
for k, e in rod.items():
    s = sp.series(e, t, 0, N).removeO()
    print(f"_ROD_{k} = (" + ", ".join(repr(float(s.coeff(t, 2 * i))) for i in range(N // 2)) + ")")
