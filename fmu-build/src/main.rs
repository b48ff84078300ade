//! fmu-build: builds the lario library in release mode and packages one FMU per model.
//!
//! `cargo run -p fmu-build [-- --out DIR] [--model NAME] [--xml-only]`
//!
//! Each `DIR/<Model>.fmu` (default `dist/`) holds `modelDescription.xml` (generated from the
//! model's variable table), `binaries/linux64/<Model>.so` (the one library, under the model's
//! identifier; the GUID picks the model at fmi2Instantiate) and `resources/` (made from the
//! Lake Como data folder, or the synthetic default without it). It also rewrites the committed
//! `modelDescription/<Model>.xml`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use lario::fmi2::xml::model_description;
use lario::models::registry;
use zip::write::SimpleFileOptions;

mod bundle;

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
}

fn parse_args() -> Result<Options, String> {
    let root = workspace_root();
    let mut options = Options {
        out: root.join("dist"),
        model: None,
        xml_only: false,
    };
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--out" => options.out = PathBuf::from(args.next().ok_or("--out needs a folder")?),
            "--model" => options.model = Some(args.next().ok_or("--model needs a name")?),
            "--xml-only" => options.xml_only = true,
            "-h" | "--help" => {
                println!("usage: fmu-build [--out DIR] [--model NAME] [--xml-only]");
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
    for entry in &models {
        let path = xml_dir.join(format!("{}.xml", entry.info.model_identifier));
        std::fs::write(&path, model_description(entry))
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    if options.xml_only {
        return Ok(());
    }
    let library = build_library(&root)?;
    let data_dir = lario::data::data_dir();
    std::fs::create_dir_all(&options.out)
        .map_err(|e| format!("cannot create {}: {e}", options.out.display()))?;
    for entry in models {
        let id = entry.info.model_identifier;
        let resources = bundle::resources_for(id, &data_dir)?;
        let fmu = options.out.join(format!("{id}.fmu"));
        write_fmu(&fmu, id, &model_description(entry), &library, &resources)?;
        println!(
            "fmu-build: wrote {} ({} resource files)",
            fmu.display(),
            resources.len()
        );
    }
    Ok(())
}

fn build_library(root: &Path) -> Result<PathBuf, String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .args(["build", "--release", "--lib", "-p", "lario"])
        .current_dir(root)
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if !status.success() {
        return Err("cargo build --release of the lario library failed".into());
    }
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"));
    let library = target.join("release/liblario.so");
    library
        .is_file()
        .then_some(library.clone())
        .ok_or_else(|| format!("{} was not built", library.display()))
}

fn write_fmu(
    fmu: &Path,
    model_identifier: &str,
    xml: &str,
    library: &Path,
    resources: &[bundle::ResourceFile],
) -> Result<(), String> {
    let so =
        std::fs::read(library).map_err(|e| format!("cannot read {}: {e}", library.display()))?;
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
    add(
        &format!("binaries/linux64/{model_identifier}.so"),
        &so,
        0o755,
    )?;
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
