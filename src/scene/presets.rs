//! The reference scenes of `reference/scenes/`, built into the binary so that
//! `heapseg scene show NAME` and every command taking a scene accept a preset name.

/// (name, TOML text) of every built-in scene.
pub const PRESETS: &[(&str, &str)] = &[
    (
        "repose-slot",
        include_str!("../../reference/scenes/repose-slot.toml"),
    ),
    (
        "repose-slot-ci",
        include_str!("../../reference/scenes/repose-slot-ci.toml"),
    ),
    (
        "segregation-slot-case1",
        include_str!("../../reference/scenes/segregation-slot-case1.toml"),
    ),
    (
        "segregation-slot-case1-ci",
        include_str!("../../reference/scenes/segregation-slot-case1-ci.toml"),
    ),
    (
        "segregation-slot-case2",
        include_str!("../../reference/scenes/segregation-slot-case2.toml"),
    ),
    (
        "segregation-slot-case2-ci",
        include_str!("../../reference/scenes/segregation-slot-case2-ci.toml"),
    ),
    (
        "segregation-slot-case3",
        include_str!("../../reference/scenes/segregation-slot-case3.toml"),
    ),
    (
        "segregation-slot-case3-ci",
        include_str!("../../reference/scenes/segregation-slot-case3-ci.toml"),
    ),
    (
        "conical-hopper",
        include_str!("../../reference/scenes/conical-hopper.toml"),
    ),
    (
        "conical-hopper-ci",
        include_str!("../../reference/scenes/conical-hopper-ci.toml"),
    ),
    (
        "bench-pour",
        include_str!("../../reference/scenes/bench-pour.toml"),
    ),
];

/// The TOML text of a built-in scene.
pub fn preset(name: &str) -> Option<&'static str> {
    PRESETS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// Names of all built-in scenes.
pub fn preset_names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}
