"""Built-in force-distribution backends, one module per method family.

Each module registers its methods with :func:`grasp_forces.register_method` on import;
the registry imports them on first use.
"""
