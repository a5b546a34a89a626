"""TC-FMP, the Text-Conditioned Flow Matching Policy, as the LeRobot policy type `tcfmp`.

Layout: LeRobot's three modules of a policy (`configuration_tcfmp`, `modeling_tcfmp`,
`processor_tcfmp`) in a subpackage beside `lerobot_tcfmp.sfp`, as `lerobot/policies/<type>/` does.
They sit directly under `lerobot_tcfmp/`, not under a `lerobot_tcfmp/policies/` level: the package
holds two policies and the rest of it (flow/, nn/, envs/, data/, receding_horizon/) serves both, so one
more level would lengthen every import and add nothing. LeRobot finds the policy class and the
processors from the config class's module (`configuration_` -> `modeling_` / `processor_` in its
dotted path, `lerobot.policies.factory`), so any package path works that has no other
`configuration_` in it. Nothing is re-exported at the old paths (`lerobot_tcfmp.configuration_tcfmp`,
...): a checkpoint names its policy only by the registered type (`config.json`'s `type`; the processor
files name LeRobot's registered steps), never by a module path.
"""
