//! `dpmc info` (the GPU adapters) and `dpmc effects` (the library of named effects).

/// `dpmc effects`: the library of named candidate effects, with each parameter's range.
pub fn effects() {
    for e in dpmc::scenario::effects::LIBRARY {
        println!("{} ({:?} stage): {}", e.name, e.stage, e.doc);
        for p in e.params {
            println!(
                "    {}.{} = {} (neutral; {} to {} {}{})",
                e.name,
                p.name,
                p.neutral,
                p.lo,
                p.hi,
                p.unit,
                if p.log { ", log scale" } else { "" }
            );
        }
    }
}

/// `dpmc info`: the GPU adapters wgpu sees and whether dpmc would use them.
pub fn adapters() {
    let adapters = dpmc::backend::gpu::adapters();
    if adapters.is_empty() {
        println!("wgpu sees no adapter: no Vulkan/Metal/DX12/GL driver is installed or visible.");
        println!("  On a GPU server install the vendor's Vulkan ICD (NVIDIA: nvidia_icd.json); for a software");
        println!("  adapter install mesa-vulkan-drivers (lavapipe). `--backend auto` runs on the CPU.");
        return;
    }
    for a in &adapters {
        let i = a.get_info();
        let l = a.limits();
        let hw = dpmc::backend::gpu::is_hardware(&i);
        println!(
            "{} [{:?}, {:?}] driver: {} {}",
            i.name, i.device_type, i.backend, i.driver, i.driver_info
        );
        println!(
            "  max storage binding {} MiB, max buffer {} MiB, max workgroups/dim {}, max invocations/workgroup {}, timestamps: {}",
            l.max_storage_buffer_binding_size >> 20,
            l.max_buffer_size >> 20,
            l.max_compute_workgroups_per_dimension,
            l.max_compute_invocations_per_workgroup,
            a.features().contains(wgpu::Features::TIMESTAMP_QUERY)
        );
        if hw {
            println!("  used by --backend gpu and --backend auto");
        } else {
            println!(
                "  software adapter: slower than the CPU path, used only with --adapter {:?}",
                i.name.split_whitespace().next().unwrap_or("")
            );
        }
    }
    if !adapters.iter().any(|a| dpmc::backend::gpu::is_hardware(&a.get_info())) {
        println!("no hardware GPU: `--backend auto` runs on the CPU.");
    }
}

/// A shell completion script of the whole command line, on stdout.
pub fn completions(shell: clap_complete::Shell) {
    use clap::CommandFactory;
    clap_complete::generate(shell, &mut super::args::Cli::command(), "dpmc", &mut std::io::stdout());
}

/// The manual page (roff) of the whole command line, or of `subcommand` (titled dpmc-NAME, as
/// the main page's SEE ALSO cites it), on stdout.
pub fn man(subcommand: Option<&str>) -> super::Done {
    use clap::CommandFactory;
    let mut cli = super::args::Cli::command();
    cli.build(); // gives the subcommands their display names, dpmc-run and so on
    let page = match subcommand {
        None => cli,
        Some(name) => match cli.find_subcommand(name) {
            Some(c) => c.clone(),
            None => {
                let names: Vec<&str> = cli.get_subcommands().map(|c| c.get_name()).collect();
                bail!(
                    "dpmc man: no subcommand `{name}`; pages exist for: {}",
                    names.join(", ")
                )
            }
        },
    };
    clap_mangen::Man::new(page)
        .render(&mut std::io::stdout())
        .map_err(|e| super::Failure::Error(e.into()))
}

/// The JSON Schema of a campaign or vessel file, generated from the types the parser reads
/// (`dpmc::campaign::schema`), so it cannot drift from what `dpmc check` accepts.
pub fn schema(file: super::args::SchemaFile) {
    use dpmc::campaign::schema::{CampaignFile, VesselFile};
    let s = match file {
        super::args::SchemaFile::Campaign => schemars::schema_for!(CampaignFile),
        super::args::SchemaFile::Vessel => schemars::schema_for!(VesselFile),
    };
    println!("{}", serde_json::to_string_pretty(&s).expect("a schema is JSON"));
}
