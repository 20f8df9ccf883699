#!/usr/bin/env python3
"""Bad-input sweep of the command line: every numeric field of a preset x 8 hostile values, each as
`rampguard run PRESET --set path=value --set numerics.dx=10` with a 30 s timeout. Counts: clear
refusals (exit 2), runs (exit 0, outputs checked finite), panics, hangs, aborts, breakdowns.

    python3 benches/bad_inputs.py target/release/rampguard fdi
"""
import subprocess, json, tomllib, itertools, sys, os, math
B=sys.argv[1]
sc=tomllib.loads(subprocess.check_output([B,"presets","fdi"],text=True))
paths=[]
def walk(o,p):
    if isinstance(o,dict):
        for k,v in o.items(): walk(v, f"{p}.{k}" if p else k)
    elif isinstance(o,list):
        if o and isinstance(o[0],dict):
            for i,v in enumerate(o): walk(v,f"{p}[{i}]")
        elif o and isinstance(o[0],(int,float)):
            for i in range(len(o)): paths.append(f"{p}[{i}]")
    elif isinstance(o,(int,float)) and not isinstance(o,bool): paths.append(p)
walk(sc,"")
vals=["-1","0","1e308","1e-300","nan","inf","-0.5","1e9"]
counts={"tried":0,"clear":0,"ran":0,"panic":0,"hang":0,"abort":0,"breakdown":0,"nonfinite":0}
bad=[]
for p,v in itertools.product(paths,vals):
    counts["tried"]+=1
    out="/tmp/rampguard-bad-inputs"
    try:
        r=subprocess.run([B,"run",*sys.argv[2:],"--no-plots","--force","--out",out,"--set",f"{p}={v}","--set","numerics.dx=10"],capture_output=True,text=True,timeout=30)
    except subprocess.TimeoutExpired:
        counts["hang"]+=1; bad.append((p,v,"hang")); continue
    if r.returncode==2 and ("=" in r.stderr or "error" in r.stderr): counts["clear"]+=1
    elif r.returncode==0:
        counts["ran"]+=1
        s=open(out+"/summary.json").read()
        if "NaN" in s or "Infinity" in s: counts["nonfinite"]+=1; bad.append((p,v,"nonfinite"))
        c=json.loads(s)["conservation"]
        if c["relative_error"] is None: counts["nonfinite"]+=1; bad.append((p,v,"null balance"))
    elif r.returncode==101 or "panicked" in r.stderr: counts["panic"]+=1; bad.append((p,v,r.stderr[-200:]))
    elif r.returncode==1: counts["breakdown"]+=1; bad.append((p,v,r.stderr[-200:]))
    else: counts["abort"]+=1; bad.append((p,v,r.returncode, r.stderr[-200:]))
print(json.dumps(counts)); 
for b in bad[:20]: print(b)
