# pybind11 module (Python issue).
