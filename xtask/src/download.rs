//! `cargo xtask download tum|bonn|neuman [--sequences a,b] [--dir datasets/]`
//!
//! Fetches the official archives of the paper's Table-I sequences, resumably (`*.part` files and
//! HTTP range requests, with automatic retries), shows a progress bar, checks the size the
//! server announced and a SHA-256 where one is known, and extracts into
//! `DIR/{tum,bonn,neuman}/<sequence>/` (a `.complete` marker makes a second run a no-op).

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use sha2::{Digest, Sha256};

/// Which benchmark.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DatasetArg {
    /// TUM RGB-D (fr3 walking/sitting).
    Tum,
    /// Bonn RGB-D Dynamic.
    Bonn,
    /// NeuMan.
    Neuman,
}

/// Arguments of `cargo xtask download`.
#[derive(Args)]
pub struct DownloadArgs {
    /// Dataset.
    #[arg(value_enum)]
    dataset: DatasetArg,
    /// Comma-separated sequence names (default: the paper's Table-I set).
    #[arg(long, value_delimiter = ',')]
    sequences: Vec<String>,
    /// Where downloads and extracted sequences go.
    #[arg(long, default_value = "datasets")]
    dir: PathBuf,
    /// Retries after an interrupted transfer (each resumes where the last stopped).
    #[arg(long, default_value_t = 3)]
    retries: u32,
}

/// TUM sequences of Table I.
pub const TUM_SEQUENCES: [&str; 7] = [
    "fr3/walking_xyz",
    "fr3/walking_halfsphere",
    "fr3/walking_static",
    "fr3/sitting_halfsphere",
    "fr3/sitting_rpy",
    "fr3/sitting_static",
    "fr3/sitting_xyz",
];
/// Bonn sequences of Table I.
pub const BONN_SEQUENCES: [&str; 6] = [
    "balloon",
    "balloon2",
    "person_tracking",
    "person_tracking2",
    "moving_nonobstructing_box",
    "moving_nonobstructing_box2",
];
/// NeuMan sequences of the paper.
pub const NEUMAN_SEQUENCES: [&str; 5] = ["bike", "citron", "jogging", "parkinglot", "seattle"];

const NEUMAN_URL: &str =
    "https://docs-assets.developer.apple.com/ml-research/datasets/neuman/dataset.zip";

/// One archive to fetch and what to take out of it.
#[derive(Clone, Debug, PartialEq)]
pub struct Source {
    /// Archive URL.
    pub url: String,
    /// Archive file name under `DIR/downloads/`.
    pub file: String,
    /// SHA-256 of the archive, where known.
    pub sha256: Option<String>,
    /// (path prefix inside the archive, folder under `DIR/<dataset>/`) for each sequence.
    pub extract: Vec<(String, String)>,
}

/// The archives for `dataset` and `sequences` (empty = the paper's set).
///
/// # Errors
/// For a sequence name that is not part of the set (the message lists the valid ones).
pub fn sources(dataset: DatasetArg, sequences: &[String]) -> anyhow::Result<Vec<Source>> {
    let known: &[&str] = match dataset {
        DatasetArg::Tum => &TUM_SEQUENCES,
        DatasetArg::Bonn => &BONN_SEQUENCES,
        DatasetArg::Neuman => &NEUMAN_SEQUENCES,
    };
    let chosen: Vec<String> = if sequences.is_empty() {
        known.iter().map(|s| (*s).to_string()).collect()
    } else {
        sequences.to_vec()
    };
    for s in &chosen {
        // TUM names may come without the "fr3/" prefix.
        let ok = known.contains(&s.as_str())
            || (dataset == DatasetArg::Tum && known.contains(&format!("fr3/{s}").as_str()));
        if !ok {
            bail!(
                "unknown {dataset:?} sequence '{s}'; known: {}",
                known.join(", ")
            );
        }
    }
    Ok(match dataset {
        DatasetArg::Tum => chosen
            .iter()
            .map(|s| {
                let name = s.trim_start_matches("fr3/");
                let folder = format!("rgbd_dataset_freiburg3_{name}");
                Source {
                    url: format!("https://cvg.cit.tum.de/rgbd/dataset/freiburg3/{folder}.tgz"),
                    file: format!("{folder}.tgz"),
                    sha256: None,
                    extract: vec![(format!("{folder}/"), folder)],
                }
            })
            .collect(),
        DatasetArg::Bonn => chosen
            .iter()
            .map(|s| {
                let folder = format!("rgbd_bonn_{s}");
                Source {
                    url: format!(
                        "https://www.ipb.uni-bonn.de/html/projects/rgbd_dynamic2019/{folder}.zip"
                    ),
                    file: format!("{folder}.zip"),
                    sha256: None,
                    extract: vec![(format!("{folder}/"), folder)],
                }
            })
            .collect(),
        // NeuMan ships every sequence in one archive.
        DatasetArg::Neuman => vec![Source {
            url: NEUMAN_URL.into(),
            file: "neuman_dataset.zip".into(),
            sha256: None,
            extract: chosen
                .iter()
                .map(|s| (format!("dataset/{s}/"), s.clone()))
                .collect(),
        }],
    })
}

pub fn run(a: &DownloadArgs) -> anyhow::Result<()> {
    // One process-wide TLS provider. ring needs only a C compiler to build (aws-lc needs
    // cmake); rustls deprecates it for lacking post-quantum key exchange, which public dataset
    // downloads do not need.
    #[allow(deprecated)]
    let _ = rustls::crypto::ring::default_provider().install_default();
    let sub = match a.dataset {
        DatasetArg::Tum => "tum",
        DatasetArg::Bonn => "bonn",
        DatasetArg::Neuman => "neuman",
    };
    for src in sources(a.dataset, &a.sequences)? {
        fetch_and_extract(&src, &a.dir.join("downloads"), &a.dir.join(sub), a.retries)?;
    }
    Ok(())
}

/// Downloads (resuming), verifies and extracts one source; skips what is already complete.
pub fn fetch_and_extract(
    src: &Source,
    downloads: &Path,
    out: &Path,
    retries: u32,
) -> anyhow::Result<()> {
    if src
        .extract
        .iter()
        .all(|(_, folder)| out.join(folder).join(".complete").is_file())
    {
        eprintln!("{}: already extracted", src.file);
        return Ok(());
    }
    std::fs::create_dir_all(downloads)
        .with_context(|| format!("creating {}", downloads.display()))?;
    let archive = downloads.join(&src.file);
    if !archive.is_file() {
        download(&src.url, &archive, retries)?;
    }
    if let Some(want) = &src.sha256 {
        let got = sha256(&archive)?;
        if &got != want {
            // A corrupt archive must not be resumed from: remove it.
            std::fs::remove_file(&archive).ok();
            bail!(
                "{}: SHA-256 {got} does not match the expected {want}; the file was removed, run again",
                archive.display()
            );
        }
    }
    extract(&archive, &src.extract, out)
        .with_context(|| format!("extracting {}", archive.display()))?;
    for (_, folder) in &src.extract {
        File::create(out.join(folder).join(".complete"))?;
    }
    eprintln!("{}: extracted to {}", src.file, out.display());
    Ok(())
}

fn sha256(path: &Path) -> anyhow::Result<String> {
    let mut f = File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// Downloads `url` to `dest` through `dest.part`, resuming with range requests.
pub fn download(url: &str, dest: &Path, retries: u32) -> anyhow::Result<()> {
    let part = dest.with_extension(format!(
        "{}.part",
        dest.extension()
            .map_or(String::new(), |e| e.to_string_lossy().into_owned())
    ));
    if let Some(parent) = dest.parent() {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_connect(Some(Duration::from_secs(30)))
        .timeout_recv_body(Some(Duration::from_secs(120)))
        .build()
        .into();
    let mut attempt = 0;
    loop {
        match download_once(&agent, url, &part) {
            Ok(()) => break,
            Err(Transfer::Interrupted(msg)) if attempt < retries => {
                attempt += 1;
                eprintln!("{msg}; resuming (retry {attempt} of {retries})");
            }
            Err(Transfer::Interrupted(msg)) => {
                bail!(
                    "{msg}; run the same command again to resume from {}",
                    part.display()
                )
            }
            Err(Transfer::Fatal(e)) => return Err(e),
        }
    }
    std::fs::rename(&part, dest)
        .with_context(|| format!("renaming {} to {}", part.display(), dest.display()))?;
    Ok(())
}

enum Transfer {
    /// Worth resuming.
    Interrupted(String),
    /// Not worth retrying.
    Fatal(anyhow::Error),
}

fn download_once(agent: &ureq::Agent, url: &str, part: &Path) -> Result<(), Transfer> {
    let have = std::fs::metadata(part).map_or(0, |m| m.len());
    let mut req = agent.get(url);
    if have > 0 {
        req = req.header("Range", format!("bytes={have}-"));
    }
    let mut resp = match req.call() {
        Ok(r) => r,
        Err(e) => {
            return Err(Transfer::Fatal(anyhow::anyhow!(
                "cannot reach {url}: {e} (offline? only package registries may be reachable here)"
            )));
        }
    };
    let status = resp.status().as_u16();
    let (mut file, offset) = match status {
        206 => (OpenOptions::new().append(true).open(part), have),
        200 => (File::create(part), 0),
        // The part file already holds everything.
        416 if have > 0 => return Ok(()),
        s => return Err(Transfer::Fatal(anyhow::anyhow!("{url}: HTTP status {s}"))),
    };
    let file = file
        .as_mut()
        .map_err(|e| Transfer::Fatal(anyhow::anyhow!("{}: {e}", part.display())))?;
    let len = resp
        .headers()
        .get("content-length")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    let total = len.map(|l| l + offset);
    let bar = match total {
        Some(t) => indicatif::ProgressBar::new(t),
        None => indicatif::ProgressBar::new_spinner(),
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} {bar:40} {bytes}/{total_bytes} {bytes_per_sec} eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message(url.rsplit('/').next().unwrap_or(url).to_string());
    bar.set_position(offset);
    let mut reader = resp.body_mut().as_reader();
    let mut buf = vec![0u8; 1 << 16];
    let mut got = offset;
    loop {
        match reader.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => {
                file.write_all(&buf[..n])
                    .map_err(|e| Transfer::Fatal(anyhow::anyhow!("{}: {e}", part.display())))?;
                got += n as u64;
                bar.set_position(got);
            }
            Err(e) => {
                bar.abandon();
                return Err(Transfer::Interrupted(format!(
                    "{url}: transfer interrupted after {got} bytes ({e})"
                )));
            }
        }
    }
    bar.finish();
    if let Some(t) = total
        && got != t
    {
        return Err(Transfer::Interrupted(format!(
            "{url}: got {got} of {t} bytes"
        )));
    }
    Ok(())
}

/// Extracts the entries under each prefix into `out/<folder>/`, rejecting paths that would
/// leave the folder.
fn extract(archive: &Path, wanted: &[(String, String)], out: &Path) -> anyhow::Result<()> {
    let name = archive.to_string_lossy();
    let place = |entry: &Path| -> Option<PathBuf> {
        let s = entry.to_string_lossy().replace('\\', "/");
        wanted.iter().find_map(|(prefix, folder)| {
            let rest = s.strip_prefix(prefix.as_str())?;
            let rel = Path::new(rest);
            let safe = rel
                .components()
                .all(|c| matches!(c, std::path::Component::Normal(_)));
            (safe && !rest.is_empty()).then(|| out.join(folder).join(rel))
        })
    };
    let mut extracted = 0usize;
    if name.ends_with(".tgz") || name.ends_with(".tar.gz") {
        let gz = flate2::read::GzDecoder::new(File::open(archive)?);
        let mut tar = tar::Archive::new(gz);
        for entry in tar.entries()? {
            let mut entry = entry?;
            let path = entry.path()?.into_owned();
            if let Some(dest) = place(&path)
                && entry.header().entry_type().is_file()
            {
                if let Some(parent) = dest.parent() {
                    std::fs::create_dir_all(parent)?;
                }
                entry.unpack(&dest)?;
                extracted += 1;
            }
        }
    } else if name.ends_with(".zip") {
        let mut zip = zip::ZipArchive::new(File::open(archive)?)?;
        for i in 0..zip.len() {
            let mut f = zip.by_index(i)?;
            let Some(path) = f.enclosed_name() else {
                continue;
            };
            if let Some(dest) = place(&path)
                && f.is_file()
            {
                if let Some(parent) = dest.parent() {
                    std::fs::create_dir_all(parent)?;
                }
                std::io::copy(&mut f, &mut File::create(&dest)?)?;
                extracted += 1;
            }
        }
    } else {
        bail!("unknown archive type");
    }
    if extracted == 0 {
        let prefixes: Vec<&str> = wanted.iter().map(|w| w.0.as_str()).collect();
        bail!("no files under {} in the archive", prefixes.join(", "));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
