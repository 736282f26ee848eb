"""The compiled runtime from Python: the CMake build, ctypes bindings, and the compilers."""
