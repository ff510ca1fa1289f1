"""The runtime: core contract, bus, shells, run modes, launcher, log format, config.

It knows no service: it imports only `schemas` (checked by the import rule of the gate)."""
