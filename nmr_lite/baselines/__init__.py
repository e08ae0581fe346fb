"""The methods NMR is compared with: midpoint, Loop, butterfly and modified butterfly subdivision, and neural subdivision."""
