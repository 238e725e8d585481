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
