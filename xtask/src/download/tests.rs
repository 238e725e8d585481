//! The downloader against a loopback HTTP server that this test starts, serving archives the
//! test builds.

#![allow(clippy::unwrap_used)]

use std::io::{BufRead, BufReader, Write};
use std::net::TcpListener;
use std::sync::{Arc, Mutex};

use super::*;

/// Serves `body` to at most `max` connections; the first response is cut after `cut` bytes
/// when set. Records the Range start of every request.
fn serve(body: Vec<u8>, cut: Option<usize>, max: usize) -> (String, Arc<Mutex<Vec<Option<u64>>>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/seq.tgz", listener.local_addr().unwrap());
    let log = Arc::new(Mutex::new(Vec::new()));
    let seen = Arc::clone(&log);
    std::thread::spawn(move || {
        for (n, stream) in listener.incoming().take(max).enumerate() {
            let mut stream = stream.unwrap();
            let mut reader = BufReader::new(stream.try_clone().unwrap());
            let mut range = None;
            loop {
                let mut line = String::new();
                if reader.read_line(&mut line).unwrap() == 0 || line == "\r\n" {
                    break;
                }
                let lower = line.to_ascii_lowercase();
                if let Some(v) = lower.strip_prefix("range: bytes=") {
                    range = v.trim().trim_end_matches('-').parse::<u64>().ok();
                }
            }
            seen.lock().unwrap().push(range);
            let start = range.unwrap_or(0) as usize;
            let rest = &body[start.min(body.len())..];
            let head = if range.is_some() {
                format!(
                    "HTTP/1.1 206 Partial Content\r\nContent-Length: {}\r\nContent-Range: bytes {start}-{}/{}\r\nConnection: close\r\n\r\n",
                    rest.len(),
                    body.len() - 1,
                    body.len()
                )
            } else {
                format!(
                    "HTTP/1.1 200 OK\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
                    rest.len()
                )
            };
            stream.write_all(head.as_bytes()).unwrap();
            let send = match cut {
                Some(k) if n == 0 => &rest[..k],
                _ => rest,
            };
            let _ = stream.write_all(send);
            let _ = stream.flush();
        }
    });
    (url, log)
}

/// A .tgz holding `rgbd_dataset_freiburg3_x/{rgb.txt, rgb/0.png}` plus padding so that
/// transfers take several reads.
fn tgz() -> Vec<u8> {
    let mut tar = tar::Builder::new(flate2::write::GzEncoder::new(
        Vec::new(),
        flate2::Compression::fast(),
    ));
    let mut add = |path: &str, data: &[u8]| {
        let mut h = tar::Header::new_gnu();
        h.set_size(data.len() as u64);
        h.set_mode(0o644);
        h.set_cksum();
        tar.append_data(&mut h, path, data).unwrap();
    };
    add("rgbd_dataset_freiburg3_x/rgb.txt", b"1.0 rgb/0.png\n");
    let noise: Vec<u8> = (0..200_000u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
        .collect();
    add("rgbd_dataset_freiburg3_x/rgb/0.png", &noise);
    tar.into_inner().unwrap().finish().unwrap()
}

fn source(url: &str, sha256: Option<String>) -> Source {
    Source {
        url: url.into(),
        file: "x.tgz".into(),
        sha256,
        extract: vec![(
            "rgbd_dataset_freiburg3_x/".into(),
            "rgbd_dataset_freiburg3_x".into(),
        )],
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pgslam-dl-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn downloads_and_extracts_then_skips_a_second_time() {
    let body = tgz();
    let (url, log) = serve(body, None, 4);
    let dir = tmp("normal");
    fetch_and_extract(&source(&url, None), &dir.join("dl"), &dir.join("tum"), 0).unwrap();
    let seq = dir.join("tum/rgbd_dataset_freiburg3_x");
    assert_eq!(
        std::fs::read_to_string(seq.join("rgb.txt")).unwrap(),
        "1.0 rgb/0.png\n"
    );
    assert_eq!(
        std::fs::metadata(seq.join("rgb/0.png")).unwrap().len(),
        200_000
    );
    fetch_and_extract(&source(&url, None), &dir.join("dl"), &dir.join("tum"), 0).unwrap();
    assert_eq!(
        log.lock().unwrap().len(),
        1,
        "the second run must not download again"
    );
}

#[test]
fn an_interrupted_transfer_resumes_with_a_range_request() {
    let body = tgz();
    let want = body.clone();
    // Automatic retry within one run.
    let (third, two_thirds) = (body.len() / 3, 2 * body.len() / 3);
    let (url, log) = serve(body.clone(), Some(third), 4);
    let dir = tmp("resume");
    download(&url, &dir.join("a.tgz"), 3).unwrap();
    assert_eq!(std::fs::read(dir.join("a.tgz")).unwrap(), want);
    assert_eq!(*log.lock().unwrap(), vec![None, Some(third as u64)]);

    // Without retries: a clear error, and the next run resumes.
    let (url, log) = serve(body, Some(two_thirds), 4);
    let e = download(&url, &dir.join("b.tgz"), 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("run the same command again to resume"), "{e}");
    download(&url, &dir.join("b.tgz"), 0).unwrap();
    assert_eq!(std::fs::read(dir.join("b.tgz")).unwrap(), want);
    assert_eq!(*log.lock().unwrap(), vec![None, Some(two_thirds as u64)]);
}

#[test]
fn a_corrupt_archive_is_an_error() {
    let good = tgz();
    let good_sha: String = Sha256::digest(&good)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let mut bad = good.clone();
    for b in bad.iter_mut().skip(1000).take(5000) {
        *b ^= 0x5a;
    }
    // With a known checksum: mismatch, and the bad file is removed.
    let (url, _) = serve(bad.clone(), None, 4);
    let dir = tmp("corrupt");
    let e = fetch_and_extract(
        &source(&url, Some(good_sha)),
        &dir.join("dl"),
        &dir.join("tum"),
        0,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("does not match"), "{e}");
    assert!(!dir.join("dl/x.tgz").exists());
    // Without one: extraction fails loudly and nothing is marked complete.
    let (url, _) = serve(bad, None, 4);
    let e = format!(
        "{:#}",
        fetch_and_extract(&source(&url, None), &dir.join("dl"), &dir.join("tum"), 0).unwrap_err()
    );
    assert!(e.contains("extracting"), "{e}");
    assert!(!dir.join("tum/rgbd_dataset_freiburg3_x/.complete").exists());
}

#[test]
fn an_unreachable_server_is_a_clear_error() {
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let dir = tmp("offline");
    std::fs::create_dir_all(&dir).unwrap();
    let e = download(
        &format!("http://127.0.0.1:{port}/x.tgz"),
        &dir.join("x.tgz"),
        0,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("cannot reach"), "{e}");
}

#[test]
fn sequence_sets_follow_table_one_and_reject_unknown_names() {
    assert_eq!(sources(DatasetArg::Tum, &[]).unwrap().len(), 7);
    assert_eq!(sources(DatasetArg::Bonn, &[]).unwrap().len(), 6);
    let neuman = sources(DatasetArg::Neuman, &["bike".into()]).unwrap();
    assert_eq!(
        neuman[0].extract,
        vec![("dataset/bike/".to_string(), "bike".to_string())]
    );
    let tum = sources(DatasetArg::Tum, &["walking_xyz".into()]).unwrap();
    assert!(
        tum[0]
            .url
            .ends_with("freiburg3/rgbd_dataset_freiburg3_walking_xyz.tgz")
    );
    let e = sources(DatasetArg::Bonn, &["kitchen".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("balloon2"), "{e}");
}
