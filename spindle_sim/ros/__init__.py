"""ROS 2 interface of spindle_sim: the only rclpy importers of the package.

``node``      the ``spindle_sim`` node (``spindle_node`` executable) and its engine
``params``    parameter specs: descriptors, embedded defaults, validation through the core
``messages``  building and reading back the published messages
``ament_index`` registering an editable install in the ament index (imports no rclpy)
"""
