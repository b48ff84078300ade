//! fmu-build: packages one FMU per model from the lario library built for each platform.
//!
//! `cargo run -p fmu-build -- --linux64 LIB.so [--win64 LIB.dll] [--out DIR] [--model NAME]`
//! or `cargo run -p fmu-build -- --xml-only`
//!
//! The Makefile builds the libraries (`make fmus`: both platforms; `make fmus-linux`: Linux
//! only) and passes them here. Each `DIR/<Model>.fmu` (default `dist/`) holds
//! `modelDescription.xml` (generated from the model's variable table), the one library under
//! the model's identifier for every platform given, `binaries/linux64/<Model>.so` and
//! `binaries/win64/<Model>.dll` (the GUID picks the model at fmi2Instantiate), and
//! `resources/` (made from the Lake Como data folder, or the synthetic default without it).
//! Each model also gets `DIR/<Model>3.fmu`, its FMI 3.0 FMU; a model's FMI 2.0 variant
//! (`ScenarioMPCEnsemble.fmu`: ScenarioMPC with the ensemble inputs its FMI 2.0 FMU leaves out)
//! is one more FMI 2.0 FMU with the model's resources.
//! It also rewrites the committed `modelDescription/<Model>.xml`.
//!
//! The Linux library must load on glibc 2.17 and later (Debian 11, Ubuntu 20.04, RHEL 7 and
//! 8): the packaging refuses one that needs a newer GLIBC symbol version.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use lario::fmi::FmiVersion;
use lario::fmi2::xml::model_description;
use lario::models::registry;
use zip::write::SimpleFileOptions;

mod bundle;
mod ssp;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("fmu-build: {message}");
            ExitCode::FAILURE
        }
    }
}

struct Options {
    out: PathBuf,
    model: Option<String>,
    xml_only: bool,
    linux64: Option<PathBuf>,
    win64: Option<PathBuf>,
}

/// The newest glibc symbol version the Linux library may need, as (major, minor).
const MAX_GLIBC: (u32, u32) = (2, 17);

fn parse_args() -> Result<Options, String> {
    let root = workspace_root();
    let mut options = Options {
        out: root.join("dist"),
        model: None,
        xml_only: false,
        linux64: None,
        win64: None,
    };
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--out" => options.out = PathBuf::from(args.next().ok_or("--out needs a folder")?),
            "--model" => options.model = Some(args.next().ok_or("--model needs a name")?),
            "--xml-only" => options.xml_only = true,
            "--linux64" => {
                options.linux64 = Some(PathBuf::from(args.next().ok_or("--linux64 needs a file")?))
            }
            "--win64" => {
                options.win64 = Some(PathBuf::from(args.next().ok_or("--win64 needs a file")?))
            }
            "-h" | "--help" => {
                println!(
                    "usage: fmu-build --linux64 LIB.so [--win64 LIB.dll] [--out DIR] [--model NAME]\n       fmu-build --xml-only"
                );
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument {other:?} (see --help)")),
        }
    }
    Ok(options)
}

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

fn run() -> Result<(), String> {
    let options = parse_args()?;
    let root = workspace_root();
    let models: Vec<_> = registry()
        .iter()
        .filter(|e| {
            options
                .model
                .as_deref()
                .is_none_or(|m| m == e.info.model_identifier)
        })
        .collect();
    if models.is_empty() {
        return Err(format!(
            "no model named {:?}",
            options.model.unwrap_or_default()
        ));
    }
    let xml_dir = root.join("modelDescription");
    std::fs::create_dir_all(&xml_dir)
        .map_err(|e| format!("cannot create {}: {e}", xml_dir.display()))?;
    for &entry in &models {
        let path = xml_dir.join(format!("{}.xml", entry.info.model_identifier));
        std::fs::write(&path, model_description(entry))
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        if !entry.serves(FmiVersion::Fmi3) {
            // An FMI 2.0 variant (ScenarioMPCEnsemble): FMI 3.0's FMU is the model's own.
            continue;
        }
        // The FMI 3.0 FMU's beside it, from the same table: <id>3.xml.
        let path = xml_dir.join(format!("{}3.xml", entry.info.model_identifier));
        std::fs::write(&path, lario::fmi3::xml::model_description(entry)?)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    update_readme(&root.join("README.md"), &models)?;
    if options.xml_only {
        return Ok(());
    }
    let mut binaries = Vec::new();
    match &options.linux64 {
        Some(so) => {
            check_glibc(so)?;
            binaries.push(("linux64", "so", read(so)?));
        }
        None => {
            return Err(
                "give the Linux library with --linux64 (make fmus builds it; see the Makefile)"
                    .into(),
            )
        }
    }
    if let Some(dll) = &options.win64 {
        binaries.push(("win64", "dll", read(dll)?));
    }
    let data_dir = lario::data::data_dir();
    std::fs::create_dir_all(&options.out)
        .map_err(|e| format!("cannot create {}: {e}", options.out.display()))?;
    for entry in models {
        let id = entry.info.model_identifier;
        // Every interface of a model bundles the model's resources.
        let resources = bundle::resources_for(entry.model, &data_dir)?;
        let fmu = options.out.join(format!("{id}.fmu"));
        write_fmu(&fmu, id, &model_description(entry), &binaries, &resources)?;
        println!(
            "fmu-build: wrote {} ({} resource files)",
            fmu.display(),
            resources.len()
        );
        if !entry.serves(FmiVersion::Fmi3) {
            continue;
        }
        // The FMI 3.0 FMU: the same library and resources under FMI 3.0's platform folders.
        let fmu3 = options.out.join(format!("{id}3.fmu"));
        let binaries3: Vec<Binary> = binaries
            .iter()
            .map(|(platform, extension, bytes)| {
                (fmi3_platform(platform), *extension, bytes.clone())
            })
            .collect();
        write_fmu(
            &fmu3,
            id,
            &lario::fmi3::xml::model_description(entry)?,
            &binaries3,
            &resources,
        )?;
        println!("fmu-build: wrote {} (FMI 3.0)", fmu3.display());
    }
    if options.model.is_none() {
        let path = options.out.join("LakeComo.ssp");
        write_ssp(&path, &options.out)?;
        println!("fmu-build: wrote {}", path.display());
    }
    Ok(())
}

/// The Lake Como closed loop as an SSP 1.0 archive of the two FMUs just written.
fn write_ssp(path: &Path, fmu_dir: &Path) -> Result<(), String> {
    let reservoir = lario::models::by_identifier("Reservoir").ok_or("no Reservoir model")?;
    let controller = lario::models::by_identifier("ScenarioMPC").ok_or("no ScenarioMPC model")?;
    let components = [
        ssp::Component {
            name: "reservoir",
            entry: reservoir,
            // The plant reads the observed inflow from its table (its default): no other unit
            // provides it.
            parameters: &["level_start", "start_date", "inflow_from_table"],
        },
        ssp::Component {
            name: "controller",
            entry: controller,
            parameters: &[
                "strategy",
                "horizon",
                "scenario_count",
                "epsilon",
                "beta",
                "seed",
                "storage_weight",
                "demand_weight",
                "dry_level",
                "flood_level",
                "area",
                "h0",
                "release_min",
                "release_max",
                "start_date",
                "solver",
            ],
        },
    ];
    let connections = [
        ("reservoir", "level", "controller", "level"),
        ("reservoir", "inflow_mean", "controller", "inflow"),
        (
            "controller",
            "release_decision",
            "reservoir",
            "release_decision",
        ),
    ];
    let info = &controller.info;
    let ssd = ssp::system_structure(
        "LakeComo",
        &components,
        &connections,
        info.default_step_s,
        info.default_stop_s,
    )?;
    let file = std::fs::File::create(path)
        .map_err(|e| format!("cannot create {}: {e}", path.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let deflated =
        SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    let mut add = |name: &str, bytes: &[u8]| -> Result<(), String> {
        zip.start_file(name, deflated.unix_permissions(0o644))
            .map_err(|e| format!("{name}: {e}"))?;
        zip.write_all(bytes).map_err(|e| format!("{name}: {e}"))
    };
    add("SystemStructure.ssd", ssd.as_bytes())?;
    for component in &components {
        let id = component.entry.info.model_identifier;
        add(
            &format!("resources/{id}.fmu"),
            &read(&fmu_dir.join(format!("{id}.fmu")))?,
        )?;
    }
    zip.finish()
        .map_err(|e| format!("cannot finish {}: {e}", path.display()))?;
    Ok(())
}

/// Rewrites each model's variable table in the README, between `<!-- variables:ID -->` and
/// `<!-- /variables:ID -->` (tests/model_description.rs checks that they are current).
fn update_readme(readme: &Path, models: &[&'static lario::fmi::ModelEntry]) -> Result<(), String> {
    let mut text = std::fs::read_to_string(readme)
        .map_err(|e| format!("cannot read {}: {e}", readme.display()))?;
    for &entry in models {
        let id = entry.info.model_identifier;
        let (open, close) = (
            format!("<!-- variables:{id} -->\n"),
            format!("<!-- /variables:{id} -->"),
        );
        let start = text
            .find(&open)
            .map(|i| i + open.len())
            .ok_or_else(|| format!("{} has no {open:?} marker", readme.display()))?;
        let end = text[start..]
            .find(&close)
            .map(|i| i + start)
            .ok_or_else(|| format!("{} has no {close:?} marker", readme.display()))?;
        text.replace_range(start..end, &lario::fmi::xml::variable_table_markdown(entry));
        // The FMI 3.0 table, between its own markers if the README has them.
        let (open, close) = (
            format!("<!-- variables3:{id} -->\n"),
            format!("<!-- /variables3:{id} -->"),
        );
        if let Some(start) = text
            .find(&open)
            .map(|i| i + open.len())
            .filter(|_| entry.serves(FmiVersion::Fmi3))
        {
            let end = text[start..]
                .find(&close)
                .map(|i| i + start)
                .ok_or_else(|| format!("{} has no {close:?} marker", readme.display()))?;
            text.replace_range(
                start..end,
                &lario::fmi3::xml::variable_table_markdown(entry)?,
            );
        }
    }
    std::fs::write(readme, text).map_err(|e| format!("cannot write {}: {e}", readme.display()))
}

/// FMI 3.0's name of an FMI 2.0 platform folder (FMI 3.0 §2.5.1.1: `<arch>-<sys>`).
fn fmi3_platform(fmi2: &str) -> &'static str {
    match fmi2 {
        "win64" => "x86_64-windows",
        _ => "x86_64-linux",
    }
}

fn read(path: &Path) -> Result<Vec<u8>, String> {
    std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

/// The GLIBC symbol versions `so` needs, from `objdump -T` (binutils).
fn glibc_versions(so: &Path) -> Result<Vec<(u32, u32)>, String> {
    let output = Command::new("objdump")
        .arg("-T")
        .arg(so)
        .output()
        .map_err(|e| format!("cannot run objdump (binutils) on {}: {e}", so.display()))?;
    if !output.status.success() {
        return Err(format!(
            "objdump -T {} failed: {}",
            so.display(),
            String::from_utf8_lossy(&output.stderr)
        ));
    }
    let text = String::from_utf8_lossy(&output.stdout);
    let mut versions: Vec<(u32, u32)> = text
        .split(|c: char| c.is_whitespace() || c == '(' || c == ')')
        .filter_map(|word| word.strip_prefix("GLIBC_"))
        .filter_map(|v| {
            let mut parts = v.split('.').map(|p| p.parse::<u32>().ok());
            Some((parts.next()??, parts.next().flatten().unwrap_or(0)))
        })
        .collect();
    versions.sort_unstable();
    versions.dedup();
    Ok(versions)
}

/// Refuses a Linux library that needs a glibc newer than [`MAX_GLIBC`].
fn check_glibc(so: &Path) -> Result<(), String> {
    let versions = glibc_versions(so)?;
    let newest = versions.last().copied().ok_or_else(|| {
        format!(
            "{} needs no GLIBC symbol version: not a glibc-linked library?",
            so.display()
        )
    })?;
    if newest > MAX_GLIBC {
        return Err(format!(
            "{} needs GLIBC_{}.{}, newer than GLIBC_{}.{}: build it with cargo zigbuild for x86_64-unknown-linux-gnu.{}.{} (make fmus)",
            so.display(),
            newest.0,
            newest.1,
            MAX_GLIBC.0,
            MAX_GLIBC.1,
            MAX_GLIBC.0,
            MAX_GLIBC.1
        ));
    }
    println!(
        "fmu-build: {} needs at most GLIBC_{}.{} (limit GLIBC_{}.{})",
        so.display(),
        newest.0,
        newest.1,
        MAX_GLIBC.0,
        MAX_GLIBC.1
    );
    Ok(())
}

/// A library for one platform: the FMI platform folder, the file extension, the bytes.
type Binary = (&'static str, &'static str, Vec<u8>);

fn write_fmu(
    fmu: &Path,
    model_identifier: &str,
    xml: &str,
    binaries: &[Binary],
    resources: &[bundle::ResourceFile],
) -> Result<(), String> {
    let file =
        std::fs::File::create(fmu).map_err(|e| format!("cannot create {}: {e}", fmu.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let deflated =
        SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    let mut add = |name: &str, bytes: &[u8], mode: u32| -> Result<(), String> {
        zip.start_file(name, deflated.unix_permissions(mode))
            .map_err(|e| format!("{name}: {e}"))?;
        zip.write_all(bytes).map_err(|e| format!("{name}: {e}"))
    };
    add("modelDescription.xml", xml.as_bytes(), 0o644)?;
    for (platform, extension, bytes) in binaries {
        add(
            &format!("binaries/{platform}/{model_identifier}.{extension}"),
            bytes,
            0o755,
        )?;
    }
    for resource in resources {
        add(
            &format!("resources/{}", resource.name),
            &resource.bytes,
            0o644,
        )?;
    }
    zip.finish()
        .map_err(|e| format!("cannot finish {}: {e}", fmu.display()))?;
    Ok(())
}
