# Plant parameters (ROS 2 --params-file format). Physics: the paper's Table 1 in SI units,
# declared read-only by the node from slidercrank_plant.params.PlantParams (one table, one place).
/**:
  ros__parameters:
    r: 0.0221        # crank radius [m] (22.1 mm)
    l: 0.127         # connecting rod length [m] (127 mm)
    k: 760.0         # spring stiffness [N/m]
    c: 1.0           # damping coefficient C [N s/m]
    m_r: 0.017       # crank mass [kg]
    m_l: 0.099       # connecting rod mass [kg]
    m_p: 0.72        # piston mass [kg]
    I_r: 2.94e-6     # crank polar inertia about the pivot [kg m^2] (2.94 kg mm^2)
    I_l: 533.0e-6    # rod polar inertia as printed [kg m^2] (533 kg mm^2 = m_l l^2/3)
    g: 9.81          # gravity in the mechanism plane, along -y [m/s^2]
    l_0: 0.050       # natural spring length at half stroke [m] (enters no equation)
    inertia_convention: paper   # 'paper' (Eq. 2 as printed) or 'consistent' (centroidal I_l)
