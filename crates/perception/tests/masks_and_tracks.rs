//! Precomputed masks read from the synthetic sequences' ground-truth folders, bad mask folders,
//! and instance ids kept stable over a sequence by the tracker.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;

mod common;

use common::synthetic;
use perception::{Class, InstanceTracker, InstanceTrackerConfig, PrecomputedMasks};
use synthetic::ScenePreset;

/// The ground-truth ids of a frame's id image.
fn ids_in(masks: &PrecomputedMasks, t: f64) -> Vec<u16> {
    let (_, ids) = masks.ids(t, 1e-3).unwrap();
    let mut v: Vec<u16> = ids.as_slice().iter().copied().filter(|i| *i != 0).collect();
    v.sort_unstable();
    v.dedup();
    v
}

#[test]
fn synthetic_ground_truth_reads_as_precomputed_masks_and_ids_stay_stable() {
    let (dir, _) = synthetic(ScenePreset::Crowd, 40, (320, 240), "tracks");
    let masks = PrecomputedMasks::open(&dir.join("masks")).unwrap();
    assert_eq!(masks.len(), 40);
    // classes.json beside masks/: one item and two persons.
    let classes: Vec<Class> = masks.classes.values().copied().collect();
    assert_eq!(classes, vec![Class::Item, Class::Person, Class::Person]);
    let mut tracker = InstanceTracker::new(InstanceTrackerConfig::default());
    // Ground-truth id → tracker id, which must never change.
    let mut seen: BTreeMap<u16, u32> = BTreeMap::new();
    let mut prev_flow: Option<flow::FlowField> = None;
    for i in 0..40 {
        let t = i as f64 / 30.0;
        let gt_ids = ids_in(&masks, t);
        let all = masks.instances(t, 1e-3).unwrap();
        assert_eq!(all.len(), gt_ids.len(), "frame {i}");
        // As the detectors do, instances below 0.3 % of the frame are not tracked (a person
        // entering shows 8 px, then 60).
        let (gt_ids, instances): (Vec<u16>, Vec<perception::Instance>) = gt_ids
            .into_iter()
            .zip(all)
            .filter(|(_, m)| m.area() * 1000 >= 3 * 320 * 240)
            .unzip();
        let events = tracker
            .update(&instances, prev_flow.as_ref(), None)
            .unwrap();
        for (gt, id) in gt_ids.iter().zip(&events.ids) {
            let first = *seen.entry(*gt).or_insert(*id);
            assert_eq!(
                first, *id,
                "frame {i}: ground-truth instance {gt} changed id"
            );
        }
        // The last frame has no flow to a next one.
        prev_flow = (i + 1 < 40)
            .then(|| flow::flo::read_flo(&dir.join(format!("flow/{t:.6}.flo"))).unwrap());
    }
    eprintln!("ground-truth → tracker ids over 40 frames: {seen:?}");
    // The item, the person in view from the start, and the one who walks in (born late).
    assert_eq!(seen.len(), 3, "{seen:?}");
    // Ids are unique: no two instances share one.
    let mut ids: Vec<u32> = seen.values().copied().collect();
    ids.dedup();
    assert_eq!(ids.len(), seen.len());
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bad_mask_folders_are_clear_errors() {
    let root = std::env::temp_dir().join(format!("perception-badmasks-{}", std::process::id()));
    let dir = root.join("masks");
    std::fs::create_dir_all(&dir).unwrap();
    let e = PrecomputedMasks::open(&dir).unwrap_err().to_string();
    assert!(e.contains("classes.json"), "{e}");
    std::fs::write(
        dir.join("classes.json"),
        "{\"0\": \"background\", \"x\": \"person\"}",
    )
    .unwrap();
    let e = PrecomputedMasks::open(&dir).unwrap_err().to_string();
    assert!(e.contains("'x'"), "{e}");
    std::fs::write(
        dir.join("classes.json"),
        "{\"0\": \"background\", \"1\": \"person\"}",
    )
    .unwrap();
    let e = PrecomputedMasks::open(&dir).unwrap_err().to_string();
    assert!(e.contains("no mask PNGs"), "{e}");
    std::fs::write(dir.join("frame.png"), b"x").unwrap();
    let e = PrecomputedMasks::open(&dir).unwrap_err().to_string();
    assert!(e.contains("timestamps"), "{e}");
    std::fs::remove_file(dir.join("frame.png")).unwrap();
    std::fs::write(dir.join("1.500000.png"), b"not a png").unwrap();
    let m = PrecomputedMasks::open(&dir).unwrap();
    let e = m.instances(1.5, 0.01).unwrap_err().to_string();
    assert!(e.contains("1.500000.png"), "{e}");
    let e = m.instances(9.0, 0.01).unwrap_err().to_string();
    assert!(e.contains("no mask within"), "{e}");
    // An id the class map does not list.
    image::GrayImage::from_raw(4, 2, vec![0, 1, 1, 0, 0, 7, 7, 0])
        .unwrap()
        .save(dir.join("1.500000.png"))
        .unwrap();
    let e = m.instances(1.5, 0.01).unwrap_err().to_string();
    assert!(e.contains("instance id 7"), "{e}");
    std::fs::remove_dir_all(root).ok();
}
