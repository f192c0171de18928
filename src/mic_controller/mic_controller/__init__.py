"""Multiple Impedance Control (Moosavian & Papadopoulos, IROS 1998) for cooperative manipulation.

``mic_controller.core`` is the ROS-free control library (numpy and Pinocchio in, numpy out);
the modules beside it are the thin ROS 2 adapters: ``mic_node``, ``mic_record``, ``mic_analyze``.
"""

__version__ = "0.1.0"
