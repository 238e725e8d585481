//! PG-SLAM's published camera ATE (Table I of the paper): RMSE and SD in centimetres.

/// (sequence key, RMSE cm, SD cm) in the paper's column order.
pub type PaperRow = (&'static str, f64, f64);

/// Bonn: balloon … moving_nonobstructing_box2.
pub const BONN: [PaperRow; 6] = [
    ("balloon", 6.4, 2.2),
    ("balloon2", 7.3, 3.4),
    ("person_tracking", 5.0, 1.9),
    ("person_tracking2", 8.5, 2.8),
    ("moving_nonobstructing_box", 4.6, 1.3),
    ("moving_nonobstructing_box2", 7.0, 2.0),
];

/// TUM fr3: walking_xyz … sitting_xyz.
pub const TUM: [PaperRow; 7] = [
    ("walking_xyz", 6.8, 2.9),
    ("walking_halfsphere", 11.7, 4.4),
    ("walking_static", 1.4, 0.6),
    ("sitting_halfsphere", 4.0, 1.5),
    ("sitting_rpy", 5.4, 2.4),
    ("sitting_static", 0.72, 0.39),
    ("sitting_xyz", 1.5, 0.5),
];

/// NeuMan: bike … seattle.
pub const NEUMAN: [PaperRow; 5] = [
    ("bike", 1.15, 0.47),
    ("citron", 2.43, 0.92),
    ("jogging", 0.78, 0.45),
    ("parkinglot", 2.39, 1.12),
    ("seattle", 0.53, 0.18),
];

/// The paper's numbers for a sequence folder name (`rgbd_bonn_balloon2`,
/// `rgbd_dataset_freiburg3_walking_xyz`, `bike`), if it is in Table I.
pub fn lookup(sequence: &str) -> Option<(f64, f64)> {
    let key = sequence
        .trim_start_matches("rgbd_bonn_")
        .trim_start_matches("rgbd_dataset_freiburg3_");
    BONN.iter()
        .chain(&TUM)
        .chain(&NEUMAN)
        .find(|r| r.0 == key)
        .map(|r| (r.1, r.2))
}

/// An ablation row of the paper: (dataset, without the part (RMSE, SD), with it), cm.
pub type AblationRow = (&'static str, (f64, f64), (f64, f64));

/// Table II: the geometric constraint of optical flows.
pub const TABLE_II: [AblationRow; 3] = [
    ("Bonn", (8.0, 3.1), (4.8, 1.6)),
    ("NeuMan", (1.3, 0.4), (0.78, 0.4)),
    ("TUM", (8.6, 3.5), (6.8, 2.9)),
];

/// Table III: localisation using the dynamic foreground.
pub const TABLE_III: [AblationRow; 3] = [
    ("Bonn", (5.4, 2.2), (4.8, 1.6)),
    ("NeuMan", (0.96, 0.4), (0.78, 0.4)),
    ("TUM", (7.6, 3.0), (6.8, 2.9)),
];

/// Table V: optimisation between neighbouring local maps.
pub const TABLE_V: [AblationRow; 3] = [
    ("TUM", (6.2, 2.3), (4.5, 1.8)),
    ("Bonn", (6.6, 2.4), (6.5, 2.2)),
    ("NeuMan", (1.5, 0.7), (1.4, 0.6)),
];

/// The dataset of a sequence folder name: `rgbd_bonn_*` Bonn, `rgbd_dataset_freiburg*` TUM,
/// a NeuMan scene's name NeuMan; `None` for any other (a synthetic sequence).
pub fn dataset_of(sequence: &str) -> Option<&'static str> {
    if sequence.starts_with("rgbd_bonn_") {
        Some("Bonn")
    } else if sequence.starts_with("rgbd_dataset_freiburg") {
        Some("TUM")
    } else if NEUMAN.iter().any(|r| r.0 == sequence) {
        Some("NeuMan")
    } else {
        None
    }
}
