"""The generated controller as a Functional Mock-up Unit (FMI 2.0 and 3.0 co-simulation).

`smcgen fmu MODEL` packs the generated C of a checked folder, a thin wrapper that maps FMI's
calls onto the controller's init/set_gains/step contract, a model description written from
the controller's layout and its laws' gain declarations, and a binary built here. What a tool
that imports it runs is the firmware's C, so its torques are the native step's, bit for bit.
"""
