#!/usr/bin/env python3
"""Prints the mpmath values (50 digits, rounded to double) that tests/elementary.rs holds
src/elementary.rs to. Independent of the code under test."""
import mpmath as mp
mp.mp.dps = 50
f = lambda x: repr(float(x))
print("exp(0.7)", f(mp.exp(mp.mpf(0.7))))
print("exp(-30.25)", f(mp.exp(mp.mpf(-30.25))))
print("exp_m1(1e-7)", f(mp.expm1(mp.mpf(1e-7))))
print("ln(3.5)", f(mp.log(mp.mpf(3.5))))
print("ln_1p(1e-9)", f(mp.log1p(mp.mpf(1e-9))))
print("log10(2e-5)", f(mp.log10(mp.mpf(2e-5))))
print("powf(1e-5, -0.15)", f(mp.power(mp.mpf(1e-5), mp.mpf(-0.15))))
print("powf(7.0, 0.85)", f(mp.power(7, mp.mpf(0.85))))
print("sin(2.5)", f(mp.sin(mp.mpf(2.5))), "cos(2.5)", f(mp.cos(mp.mpf(2.5))))
print("tan(0.3)", f(mp.tan(mp.mpf(0.3))))
print("atan2(1, -2)", f(mp.atan2(1, -2)))
z = mp.exp(mp.mpc(mp.mpf(0.3), 2))
print("exp(0.3+2i)", f(z.real), f(z.imag))
l = mp.log(mp.mpc(-1, 1))
print("ln(-1+i)", f(l.real), f(l.imag))
