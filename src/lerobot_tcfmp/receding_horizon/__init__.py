"""What TC-FMP (`lerobot_tcfmp.tcfmp`) and SFP (`lerobot_tcfmp.sfp`) share: the configuration base
(`configuration.RecedingHorizonConfig`) and the LeRobot policy shell (`modeling.RecedingHorizonPolicy`)
of a receding-horizon policy that encodes H_o observations and executes H_a actions per chunk.

Neither class is a LeRobot policy type: nothing here is registered, and the module names avoid
LeRobot's `configuration_<type>` / `modeling_<type>` / `processor_<type>` convention on purpose.
"""
