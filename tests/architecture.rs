//! The shape of src/, checked by parsing every module with `syn`:
//!
//! 1. **Layers.** Each top-level module (`src/foo.rs` or `src/foo/`) has a rank in the layer
//!    table of ARCHITECTURE.md (read by [`DocTable`]);
//!    a module may use only modules of a lower rank. Same-rank use is forbidden unless the
//!    pair is in [`SAME_RANK_ALLOWED`]. The root files (`lib.rs`, `main.rs`) are exempt.
//! 2. **No circles between files.** Every `crate::`/`super::`/`self::` path (and relative
//!    paths into child modules) is resolved to the file that defines the named item, following
//!    re-exports, and the file graph must have no cycle.
//! 3. **One definition per type name.** Each `struct`/`enum`/`trait`/`type`/`union` name is
//!    defined once in src/, so a name in a trace, an error or a log always means one thing.
//! 4. **What each module may use.** Every use of another top-level module is allowed by its
//!    row's "may use" cell (`—`, `0–N`, or a list of modules), and every row names a module
//!    src/ has.
//! 5. **The whole tree.** The checks read as many `.rs` files as src/ holds, and found the
//!    paths and definitions in them (a parser that read nothing would pass 1-4).
//!
//! Code under `#[cfg(test)]` (items and whole `#[cfg(test)] mod x;` files) is ignored: tests
//! may reach anywhere. Parsing with syn (not a text scan) means comments, doc comments, string
//! and raw-string literals and lifetimes can never be mistaken for paths.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::path::Path;
use std::sync::OnceLock;

use proc_macro2::{Spacing, Span, TokenStream, TokenTree};
use syn::punctuated::Punctuated;
use syn::visit::{self, Visit};

/// Same-rank uses that are allowed after all, as `(user, used)`. Modules at one rank are peers
/// and a sideways import usually means one of them belongs lower, so each pair here would be
/// an exception with a reason. There is none.
const SAME_RANK_ALLOWED: &[(&str, &str)] = &[];

// ---------------------------------------------------------------------------------------------
// The three checks on the real tree.

#[test]
fn layers_are_respected() {
    let problems = check_layers(src_tree(), &documented_layers().layers());
    assert!(
        problems.is_empty(),
        "\n{} layer violation(s): a module may use only modules of a lower rank \
         (the layer table of ARCHITECTURE.md):\n{}\n",
        problems.len(),
        problems.join("\n")
    );
}

#[test]
fn modules_use_only_what_architecture_md_says_they_may() {
    let table = documented_layers();
    let mut problems = check_may_use(module_uses(src_tree()), table);
    let in_src: BTreeSet<String> = top_level_modules(src_tree()).into_keys().collect();
    for row in &table.rows {
        if !in_src.contains(&row.module) {
            problems.push(format!(
                "ARCHITECTURE.md lists `{}`, which src/ does not have",
                row.module
            ));
        }
    }
    assert!(
        problems.is_empty(),
        "\n{} use(s) beyond the \"may use\" column of ARCHITECTURE.md's layer table:\n{}\n",
        problems.len(),
        problems.join("\n")
    );
}

#[test]
fn every_file_of_src_was_read_and_parsed() {
    fn count_rs(dir: &Path) -> usize {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .map(|p| {
                if p.is_dir() {
                    count_rs(&p)
                } else {
                    usize::from(p.extension().is_some_and(|e| e == "rs"))
                }
            })
            .sum()
    }
    let on_disk = count_rs(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"));
    let tree = src_tree();
    assert!(
        on_disk > 50,
        "src/ has only {on_disk} .rs files: the wrong directory?"
    );
    assert_eq!(
        tree.files.len() + tree.orphans.len(),
        on_disk,
        "the checks read {} files (and {} orphans) of the {on_disk} under src/",
        tree.files.len(),
        tree.orphans.len()
    );
    // Parsed, not just listed: the library's files name each other thousands of times.
    let refs: usize = tree.files.iter().map(|f| f.refs.len()).sum();
    let defs: usize = tree.files.iter().map(|f| f.defs.len()).sum();
    assert!(
        refs > 1000 && defs > 200,
        "{refs} paths and {defs} definitions found"
    );
    assert!(
        module_uses(tree).len() > 100,
        "too few uses between modules found"
    );
}

#[test]
fn no_import_cycles_between_files() {
    let cycles = find_cycles(src_tree());
    assert!(
        cycles.is_empty(),
        "\n{} import cycle(s) between files (each edge: the line that creates it):\n{}\n",
        cycles.len(),
        cycles.join("\n")
    );
}

#[test]
fn type_names_are_defined_once() {
    let duplicates = duplicate_types(src_tree());
    assert!(
        duplicates.is_empty(),
        "\n{} type name(s) defined more than once in src/ (rename one of them):\n{}\n",
        duplicates.len(),
        duplicates.join("\n")
    );
}

/// src/ parsed once for the three tests (they run in parallel threads).
fn src_tree() -> &'static Tree {
    static TREE: OnceLock<Tree> = OnceLock::new();
    TREE.get_or_init(|| {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut sources = BTreeMap::new();
        read_sources(root, &root.join("src"), &mut sources);
        let tree = Tree::parse(&sources, &env!("CARGO_PKG_NAME").replace('-', "_"))
            .unwrap_or_else(|e| panic!("{e}"));
        for orphan in &tree.orphans {
            eprintln!("note: {orphan} is not reached by any `mod` declaration; not checked");
        }
        tree
    })
}

/// Every `.rs` file under `dir`, keyed by its path relative to the crate with `/` separators
/// (`src/run/trace.rs`), so reports and the inline unit tests use the same names.
fn read_sources(root: &Path, dir: &Path, out: &mut BTreeMap<String, String>) {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for entry in entries {
        let path = entry.expect("directory entry").path();
        if path.is_dir() {
            read_sources(root, &path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let rel = path.strip_prefix(root).expect("under the crate root");
            let rel = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy())
                .collect::<Vec<_>>();
            let text = std::fs::read_to_string(&path).expect("readable source");
            out.insert(rel.join("/"), text);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// What each file says, reduced to plain data (syn's spans are neither Send nor Sync, and the
// tests share one parse through a static).

/// The two crates built from src/: the library (`lib.rs`) and the binary (`main.rs`), which
/// reaches the library as `lcsim::...`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Crate {
    Lib,
    Bin,
}

/// A module: its crate and its path from the crate root (empty for lib.rs and main.rs).
type ModKey = (Crate, Vec<String>);

/// A path as written in one module.
#[derive(Debug)]
struct Ref {
    /// The module the path is written in (inline `mod` blocks included).
    scope: Vec<String>,
    segs: Vec<String>,
    /// `::a::b`: the first segment is a crate, never a child module.
    leading_colon: bool,
    /// The line of the path's first segment (for a grouped `use`, the line it starts on).
    line: usize,
    /// Set when the path is a leaf of a `use` tree.
    import: Option<Import>,
}

#[derive(Debug)]
struct Import {
    /// The name the `use` brings into scope (`None` for a glob or `as _`).
    local: Option<String>,
    glob: bool,
    /// `pub use` (any `pub(...)` too): a re-export.
    public: bool,
}

#[derive(Debug)]
struct Def {
    scope: Vec<String>,
    name: String,
    kind: &'static str,
    line: usize,
    /// Defined directly in a module, so reachable by path (not inside a function body).
    module_level: bool,
}

#[derive(Debug)]
struct ModDecl {
    scope: Vec<String>,
    name: String,
    line: usize,
    test_only: bool,
    /// `mod x { ... }` rather than `mod x;`.
    inline: bool,
}

#[derive(Debug)]
struct FileFacts {
    rel: String,
    krate: Crate,
    module: Vec<String>,
    /// Compiled only for tests (declared under `#[cfg(test)]`, or inside such a module).
    test_only: bool,
    refs: Vec<Ref>,
    defs: Vec<Def>,
    mod_decls: Vec<ModDecl>,
    /// Every identifier in the file's code outside `use` items: tells whether a `pub use`
    /// is also used by the file itself or only passed through.
    used_idents: BTreeSet<String>,
}

fn line_of(span: Span) -> usize {
    span.start().line
}

/// Whether `#[cfg(...)]` among `attrs` compiles the item only for tests: `test`, or `all(..)`
/// with such a member, or `any(..)` whose members all are.
fn is_test_only(attrs: &[syn::Attribute]) -> bool {
    fn implies_test(meta: &syn::Meta) -> bool {
        match meta {
            syn::Meta::Path(p) => p.is_ident("test"),
            syn::Meta::List(list) => {
                let Ok(items) =
                    list.parse_args_with(Punctuated::<syn::Meta, syn::Token![,]>::parse_terminated)
                else {
                    return false;
                };
                if list.path.is_ident("all") {
                    items.iter().any(implies_test)
                } else if list.path.is_ident("any") {
                    !items.is_empty() && items.iter().all(implies_test)
                } else {
                    false
                }
            }
            syn::Meta::NameValue(_) => false,
        }
    }
    attrs.iter().any(|a| match &a.meta {
        syn::Meta::List(list) if list.path.is_ident("cfg") => list
            .parse_args::<syn::Meta>()
            .is_ok_and(|m| implies_test(&m)),
        _ => false,
    })
}

fn item_attrs(item: &syn::Item) -> &[syn::Attribute] {
    use syn::Item::*;
    match item {
        Const(i) => &i.attrs,
        Enum(i) => &i.attrs,
        ExternCrate(i) => &i.attrs,
        Fn(i) => &i.attrs,
        ForeignMod(i) => &i.attrs,
        Impl(i) => &i.attrs,
        Macro(i) => &i.attrs,
        Mod(i) => &i.attrs,
        Static(i) => &i.attrs,
        Struct(i) => &i.attrs,
        Trait(i) => &i.attrs,
        TraitAlias(i) => &i.attrs,
        Type(i) => &i.attrs,
        Union(i) => &i.attrs,
        Use(i) => &i.attrs,
        _ => &[],
    }
}

/// The name an item defines in its module's namespace, and its kind; the kinds `struct`,
/// `enum`, `trait`, `type` and `union` are the type names of check 3.
fn item_name(item: &syn::Item) -> Option<(&syn::Ident, &'static str)> {
    use syn::Item::*;
    match item {
        Struct(i) => Some((&i.ident, "struct")),
        Enum(i) => Some((&i.ident, "enum")),
        Trait(i) => Some((&i.ident, "trait")),
        TraitAlias(i) => Some((&i.ident, "trait")),
        Type(i) => Some((&i.ident, "type")),
        Union(i) => Some((&i.ident, "union")),
        Fn(i) => Some((&i.sig.ident, "fn")),
        Const(i) => Some((&i.ident, "const")),
        Static(i) => Some((&i.ident, "static")),
        Macro(i) => i.ident.as_ref().map(|id| (id, "macro")),
        ExternCrate(i) => Some((i.rename.as_ref().map_or(&i.ident, |r| &r.1), "crate")),
        _ => None,
    }
}

const TYPE_KINDS: &[&str] = &["struct", "enum", "trait", "type", "union"];

/// Walks one file's syntax tree, skipping everything under `#[cfg(test)]`.
struct Collector<'a> {
    facts: &'a mut FileFacts,
    scope: Vec<String>,
    /// How many blocks (function bodies, ...) enclose the current item.
    block_depth: usize,
}

impl Collector<'_> {
    fn add_ref(
        &mut self,
        segs: Vec<String>,
        leading_colon: bool,
        line: usize,
        import: Option<Import>,
    ) {
        let scope = self.scope.clone();
        self.facts.refs.push(Ref {
            scope,
            segs,
            leading_colon,
            line,
            import,
        });
    }

    fn mod_decl(&mut self, m: &syn::ItemMod, test_only: bool) {
        self.facts.mod_decls.push(ModDecl {
            scope: self.scope.clone(),
            name: m.ident.to_string(),
            line: line_of(m.ident.span()),
            test_only,
            inline: m.content.is_some(),
        });
    }

    fn use_tree(
        &mut self,
        tree: &syn::UseTree,
        prefix: &mut Vec<String>,
        first_line: Option<usize>,
        public: bool,
        leading_colon: bool,
    ) {
        let leaf = |this: &mut Self, ident: &syn::Ident, local: Option<String>, glob: bool| {
            let line = first_line.unwrap_or_else(|| line_of(ident.span()));
            let mut segs = prefix.clone();
            if !glob && ident != "self" {
                segs.push(ident.to_string());
            }
            let local = local.or_else(|| (!glob).then(|| segs.last().cloned()).flatten());
            this.add_ref(
                segs,
                leading_colon,
                line,
                Some(Import {
                    local,
                    glob,
                    public,
                }),
            );
        };
        match tree {
            syn::UseTree::Path(p) => {
                let line = first_line.or(Some(line_of(p.ident.span())));
                prefix.push(p.ident.to_string());
                self.use_tree(&p.tree, prefix, line, public, leading_colon);
                prefix.pop();
            }
            syn::UseTree::Name(n) => leaf(self, &n.ident, None, false),
            syn::UseTree::Rename(r) => {
                let local = (r.rename != "_").then(|| r.rename.to_string());
                // `use x as _` brings no name into scope, but still depends on x.
                let local = local.or(Some(String::new()));
                leaf(self, &r.ident, local, false);
            }
            syn::UseTree::Glob(g) => {
                let ident = syn::Ident::new("self", g.star_token.span);
                leaf(self, &ident, None, true);
            }
            syn::UseTree::Group(g) => {
                for t in &g.items {
                    self.use_tree(t, prefix, first_line, public, leading_colon);
                }
            }
        }
    }

    /// Paths inside macro invocations (`format!`, `assert!`, `macro_rules!` bodies) are plain
    /// tokens to syn: pick out every `a::b::c` chain (`$crate::x` gives `crate::x`).
    fn scan_tokens(&mut self, tokens: TokenStream) {
        let tts: Vec<TokenTree> = tokens.into_iter().collect();
        let mut i = 0;
        while i < tts.len() {
            match &tts[i] {
                TokenTree::Group(g) => {
                    self.scan_tokens(g.stream());
                    i += 1;
                }
                TokenTree::Ident(first) => {
                    let mut segs = vec![first.to_string()];
                    let mut j = i + 1;
                    while let (
                        Some(TokenTree::Punct(a)),
                        Some(TokenTree::Punct(b)),
                        Some(TokenTree::Ident(next)),
                    ) = (tts.get(j), tts.get(j + 1), tts.get(j + 2))
                    {
                        if a.as_char() != ':' || a.spacing() != Spacing::Joint || b.as_char() != ':'
                        {
                            break;
                        }
                        segs.push(next.to_string());
                        j += 3;
                    }
                    self.facts.used_idents.extend(segs.iter().cloned());
                    if segs.len() >= 2 {
                        self.add_ref(segs, false, line_of(first.span()), None);
                    }
                    i = j;
                }
                _ => i += 1,
            }
        }
    }
}

impl<'ast> Visit<'ast> for Collector<'_> {
    fn visit_item(&mut self, item: &'ast syn::Item) {
        if is_test_only(item_attrs(item)) {
            if let syn::Item::Mod(m) = item {
                self.mod_decl(m, true);
            }
            return;
        }
        match item {
            syn::Item::Use(u) => {
                let public = !matches!(u.vis, syn::Visibility::Inherited);
                self.use_tree(
                    &u.tree,
                    &mut Vec::new(),
                    None,
                    public,
                    u.leading_colon.is_some(),
                );
                return;
            }
            syn::Item::Mod(m) => {
                self.mod_decl(m, false);
                if let Some((_, items)) = &m.content {
                    self.scope.push(m.ident.to_string());
                    let depth = std::mem::take(&mut self.block_depth);
                    for i in items {
                        self.visit_item(i);
                    }
                    self.block_depth = depth;
                    self.scope.pop();
                }
                return;
            }
            _ => {}
        }
        if let Some((ident, kind)) = item_name(item) {
            self.facts.defs.push(Def {
                scope: self.scope.clone(),
                name: ident.to_string(),
                kind,
                line: line_of(ident.span()),
                module_level: self.block_depth == 0,
            });
        }
        visit::visit_item(self, item);
    }

    fn visit_block(&mut self, block: &'ast syn::Block) {
        self.block_depth += 1;
        visit::visit_block(self, block);
        self.block_depth -= 1;
    }

    fn visit_impl_item(&mut self, item: &'ast syn::ImplItem) {
        let attrs = match item {
            syn::ImplItem::Const(i) => &i.attrs[..],
            syn::ImplItem::Fn(i) => &i.attrs,
            syn::ImplItem::Type(i) => &i.attrs,
            syn::ImplItem::Macro(i) => &i.attrs,
            _ => &[],
        };
        if !is_test_only(attrs) {
            visit::visit_impl_item(self, item);
        }
    }

    fn visit_trait_item(&mut self, item: &'ast syn::TraitItem) {
        let attrs = match item {
            syn::TraitItem::Const(i) => &i.attrs[..],
            syn::TraitItem::Fn(i) => &i.attrs,
            syn::TraitItem::Type(i) => &i.attrs,
            syn::TraitItem::Macro(i) => &i.attrs,
            _ => &[],
        };
        if !is_test_only(attrs) {
            visit::visit_trait_item(self, item);
        }
    }

    fn visit_local(&mut self, local: &'ast syn::Local) {
        if !is_test_only(&local.attrs) {
            visit::visit_local(self, local);
        }
    }

    fn visit_field(&mut self, field: &'ast syn::Field) {
        if !is_test_only(&field.attrs) {
            visit::visit_field(self, field);
        }
    }

    fn visit_variant(&mut self, variant: &'ast syn::Variant) {
        if !is_test_only(&variant.attrs) {
            visit::visit_variant(self, variant);
        }
    }

    fn visit_arm(&mut self, arm: &'ast syn::Arm) {
        if !is_test_only(&arm.attrs) {
            visit::visit_arm(self, arm);
        }
    }

    /// `pub(in crate::x)` restricts who may see an item; it is not a use of `x`.
    fn visit_visibility(&mut self, _: &'ast syn::Visibility) {}

    /// Attributes hold doc comments and derive/serde arguments, not uses of modules.
    fn visit_attribute(&mut self, _: &'ast syn::Attribute) {}

    fn visit_path(&mut self, path: &'ast syn::Path) {
        let segs: Vec<String> = path.segments.iter().map(|s| s.ident.to_string()).collect();
        self.facts.used_idents.extend(segs.iter().cloned());
        if segs.len() >= 2 {
            let line = line_of(path.segments[0].ident.span());
            self.add_ref(segs, path.leading_colon.is_some(), line, None);
        }
        visit::visit_path(self, path);
    }

    fn visit_macro(&mut self, mac: &'ast syn::Macro) {
        self.visit_path(&mac.path);
        self.scan_tokens(mac.tokens.clone());
    }
}

// ---------------------------------------------------------------------------------------------
// The module tree and path resolution.

/// src/ as modules: every file reached from lib.rs and main.rs through `mod` declarations.
struct Tree {
    files: Vec<FileFacts>,
    /// The library's name as the binary writes it (`lcsim`).
    crate_name: String,
    /// Every module (file or inline) and the index of the file that holds it.
    modules: BTreeMap<ModKey, usize>,
    /// Names defined directly in each module (items, inline modules).
    defs: BTreeMap<ModKey, BTreeSet<String>>,
    /// `.rs` files under src/ that no `mod` declaration reaches.
    orphans: Vec<String>,
}

/// Where a path leads.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    /// The path names a module (held by this file).
    Module(usize),
    /// The path names an item defined in this file (or something in it: a variant, a method).
    Item(usize),
}

impl Target {
    fn file(self) -> usize {
        match self {
            Target::Module(f) | Target::Item(f) => f,
        }
    }
}

/// Re-exports are followed at most this deep (a guard against `use` loops).
const MAX_DEPTH: usize = 16;

impl Tree {
    /// Parses the files reached from `src/lib.rs` and `src/main.rs` in `sources`.
    fn parse(sources: &BTreeMap<String, String>, crate_name: &str) -> Result<Tree, String> {
        let mut queue: VecDeque<(String, Crate, Vec<String>, bool)> =
            [("src/lib.rs", Crate::Lib), ("src/main.rs", Crate::Bin)]
                .into_iter()
                .filter(|(rel, _)| sources.contains_key(*rel))
                .map(|(rel, krate)| (rel.to_string(), krate, Vec::new(), false))
                .collect();
        let mut files = Vec::new();
        let mut reached = BTreeSet::new();
        while let Some((rel, krate, module, test_only)) = queue.pop_front() {
            if !reached.insert(rel.clone()) {
                continue;
            }
            let ast = syn::parse_file(&sources[&rel])
                .map_err(|e| format!("{rel}:{}: cannot parse: {e}", line_of(e.span())))?;
            let mut facts = FileFacts {
                rel: rel.clone(),
                krate,
                module: module.clone(),
                test_only,
                refs: Vec::new(),
                defs: Vec::new(),
                mod_decls: Vec::new(),
                used_idents: BTreeSet::new(),
            };
            let mut collector = Collector {
                facts: &mut facts,
                scope: module.clone(),
                block_depth: 0,
            };
            collector.visit_file(&ast);
            for decl in facts.mod_decls.iter().filter(|d| !d.inline) {
                // Children of `a/b.rs` live in `a/b/`, of `a/mod.rs` (and the roots) in `a/`.
                let (dir, name) = rel.rsplit_once('/').expect("a path under src/");
                let mut dir = dir.to_string();
                if !matches!(name, "mod.rs" | "lib.rs" | "main.rs") {
                    dir = format!("{dir}/{}", name.trim_end_matches(".rs"));
                }
                for inline in &decl.scope[module.len()..] {
                    dir = format!("{dir}/{inline}");
                }
                let candidates = [
                    format!("{dir}/{}.rs", decl.name),
                    format!("{dir}/{}/mod.rs", decl.name),
                ];
                let Some(child) = candidates.iter().find(|c| sources.contains_key(*c)) else {
                    return Err(format!(
                        "{rel}:{}: `mod {};` has no file {} or {}",
                        decl.line, decl.name, candidates[0], candidates[1]
                    ));
                };
                let mut child_module = decl.scope.clone();
                child_module.push(decl.name.clone());
                queue.push_back((
                    child.clone(),
                    krate,
                    child_module,
                    test_only || decl.test_only,
                ));
            }
            files.push(facts);
        }

        let mut modules = BTreeMap::new();
        let mut defs: BTreeMap<ModKey, BTreeSet<String>> = BTreeMap::new();
        for (i, f) in files.iter().enumerate() {
            modules.insert((f.krate, f.module.clone()), i);
            for d in f.mod_decls.iter().filter(|d| d.inline && !d.test_only) {
                let mut m = d.scope.clone();
                m.push(d.name.clone());
                modules.insert((f.krate, m), i);
                defs.entry((f.krate, d.scope.clone()))
                    .or_default()
                    .insert(d.name.clone());
            }
            for d in f.defs.iter().filter(|d| d.module_level) {
                defs.entry((f.krate, d.scope.clone()))
                    .or_default()
                    .insert(d.name.clone());
            }
        }
        let orphans = sources
            .keys()
            .filter(|k| !reached.contains(*k))
            .cloned()
            .collect();
        Ok(Tree {
            files,
            crate_name: crate_name.to_string(),
            modules,
            defs,
            orphans,
        })
    }

    /// The absolute form of a path written in module `scope` of `krate`, if it points into
    /// src/: `crate::`, `self::`, `super::`, `lcsim::`, or a child module of `scope`. With
    /// `aliases`, a first segment imported by a `use` in `scope` is replaced by what it imports
    /// (`use crate::run; run::trace::X` leads to `run/trace.rs`).
    fn absolute(
        &self,
        krate: Crate,
        scope: &[String],
        r: &Ref,
        aliases: bool,
        depth: usize,
    ) -> Option<ModKey> {
        let (first, rest) = r.segs.split_first()?;
        let join =
            |base: &[String], rest: &[String]| base.iter().chain(rest).cloned().collect::<Vec<_>>();
        match first.as_str() {
            "crate" => Some((krate, rest.to_vec())),
            "self" => Some((krate, join(scope, rest))),
            "super" => {
                let mut base = scope.to_vec();
                let mut rest = &r.segs[..];
                while let Some(("super", tail)) = rest.split_first().map(|(s, t)| (s.as_str(), t)) {
                    base.pop()?;
                    rest = tail;
                }
                Some((krate, join(&base, rest)))
            }
            _ if r.leading_colon => {
                (*first == self.crate_name).then(|| (Crate::Lib, rest.to_vec()))
            }
            _ => {
                let child = join(scope, std::slice::from_ref(first));
                if self.modules.contains_key(&(krate, child)) {
                    return Some((krate, join(scope, &r.segs)));
                }
                // Only module aliases: a path through an imported item (`CliError::Usage`)
                // depends on what the `use` already did.
                if aliases && depth < MAX_DEPTH {
                    if let Some(target) = self.import_target(krate, scope, first, depth + 1) {
                        if let Some(Target::Module(_)) = self.resolve(&target, depth + 1) {
                            return Some((target.0, join(&target.1, rest)));
                        }
                    }
                }
                (*first == self.crate_name).then(|| (Crate::Lib, rest.to_vec()))
            }
        }
    }

    /// What `use` in module `scope` brings in as `name`, if it is in src/.
    fn import_target(
        &self,
        krate: Crate,
        scope: &[String],
        name: &str,
        depth: usize,
    ) -> Option<ModKey> {
        let file = &self.files[*self.modules.get(&(krate, scope.to_vec()))?];
        file.refs
            .iter()
            .filter(|r| r.scope == scope)
            .find(|r| {
                r.import
                    .as_ref()
                    .is_some_and(|i| i.local.as_deref() == Some(name))
            })
            .and_then(|r| self.absolute(krate, scope, r, false, depth))
    }

    /// The file that defines what an absolute path names, following `use` re-exports (so
    /// `super::Thing`, re-exported by mod.rs from a sibling, leads to the sibling). `None`
    /// when the path leaves src/ (a re-exported external item) or cannot be resolved.
    fn resolve(&self, path: &ModKey, depth: usize) -> Option<Target> {
        if depth > MAX_DEPTH {
            return None;
        }
        let (krate, segs) = path;
        // The deepest module named by a prefix of the path.
        let (module, rest) = (0..=segs.len())
            .rev()
            .map(|n| (segs[..n].to_vec(), &segs[n..]))
            .find(|(m, _)| self.modules.contains_key(&(*krate, m.clone())))?;
        let key = (*krate, module);
        let file = self.modules[&key];
        let Some(name) = rest.first() else {
            return Some(Target::Module(file));
        };
        if self.defs.get(&key).is_some_and(|d| d.contains(name)) {
            return Some(Target::Item(file));
        }
        let facts = &self.files[file];
        let imports = facts.refs.iter().filter(|r| r.scope == key.1);
        let mut globs = Vec::new();
        for r in imports {
            let Some(import) = &r.import else { continue };
            if import.glob {
                globs.push(r);
            } else if import.local.as_deref() == Some(name.as_str()) {
                let (k, mut target) = self.absolute(*krate, &key.1, r, false, depth + 1)?;
                target.extend(rest[1..].iter().cloned());
                return self.resolve(&(k, target), depth + 1);
            }
        }
        for r in globs {
            let Some((k, mut target)) = self.absolute(*krate, &key.1, r, false, depth + 1) else {
                continue;
            };
            target.push(name.clone());
            if let Some(Target::Item(f)) = self.resolve(&(k, target), depth + 1) {
                if self.files[f]
                    .defs
                    .iter()
                    .any(|d| d.module_level && d.name == *name)
                {
                    return Some(Target::Item(f));
                }
            }
        }
        // Not found (e.g. generated by a macro): the module's own file is the best answer.
        Some(Target::Item(file))
    }
}

// ---------------------------------------------------------------------------------------------
// Check 1: layers.

struct Layers {
    rank: BTreeMap<String, usize>,
    allowed: BTreeSet<(String, String)>,
}

impl Layers {
    fn new(table: &[&[&str]], allowed: &[(&str, &str)]) -> Layers {
        let mut rank = BTreeMap::new();
        for (r, row) in table.iter().enumerate() {
            for m in *row {
                assert!(
                    rank.insert(m.to_string(), r).is_none(),
                    "`{m}` appears twice in the layer table"
                );
            }
        }
        let allowed = allowed
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect();
        Layers { rank, allowed }
    }
}

/// The top-level modules of src/ (not lib.rs, main.rs), each with its file or folder.
fn top_level_modules(tree: &Tree) -> BTreeMap<String, String> {
    let mut top_level = BTreeMap::new();
    for rel in tree
        .files
        .iter()
        .filter(|f| !f.test_only)
        .map(|f| &f.rel)
        .chain(&tree.orphans)
    {
        let Some(rest) = rel.strip_prefix("src/") else {
            continue;
        };
        let top = rest.split('/').next().unwrap_or(rest);
        if !matches!(top, "lib.rs" | "main.rs") {
            let name = top.trim_end_matches(".rs");
            top_level
                .entry(name.to_string())
                .or_insert_with(|| format!("src/{top}"));
        }
    }
    top_level
}

/// What a row of ARCHITECTURE.md's layer table lets its module use.
#[derive(Debug, Clone, PartialEq)]
enum MayUse {
    /// `—`: no other module.
    Nothing,
    /// `0–N`: any module of rank N or lower.
    UpTo(usize),
    /// `a, b`: these modules only.
    Only(BTreeSet<String>),
}

/// A row of the layer table.
#[derive(Debug, Clone, PartialEq)]
struct DocLayer {
    rank: usize,
    module: String,
    may_use: MayUse,
}

/// The layer table of ARCHITECTURE.md: `| layer | module | purpose | may use |`.
struct DocTable {
    rows: Vec<DocLayer>,
}

impl DocTable {
    /// The table's rows from the document's text; an error names the row it cannot read.
    fn parse(text: &str) -> Result<DocTable, String> {
        let mut lines = text
            .lines()
            .skip_while(|l| !l.starts_with("| layer | module |"));
        if lines.next().is_none() {
            return Err("no `| layer | module | purpose | may use |` table".into());
        }
        let mut rows = Vec::new();
        for line in lines.skip(1).take_while(|l| l.starts_with('|')) {
            let cells: Vec<&str> = line.split('|').map(str::trim).collect();
            let [_, rank, module, .., may_use, _] = cells.as_slice() else {
                return Err(format!("a row of fewer than four cells: {line}"));
            };
            let rank = rank
                .parse()
                .map_err(|_| format!("layer `{rank}`: {line}"))?;
            let module = module
                .split('`')
                .nth(1)
                .ok_or_else(|| format!("no `module` in: {line}"))?
                .to_string();
            rows.push(DocLayer {
                rank,
                module,
                may_use: Self::may_use(may_use)
                    .ok_or_else(|| format!("may use `{may_use}`: {line}"))?,
            });
        }
        if rows.is_empty() {
            return Err("the layer table has no rows".into());
        }
        Ok(DocTable { rows })
    }

    fn may_use(cell: &str) -> Option<MayUse> {
        if cell == "—" || cell == "-" {
            return Some(MayUse::Nothing);
        }
        if let Some((low, high)) = cell.split_once('–') {
            return (low.trim() == "0")
                .then(|| high.trim().parse().ok().map(MayUse::UpTo))
                .flatten();
        }
        let names: BTreeSet<String> = cell
            .split(',')
            .map(|n| n.trim().trim_matches('`').to_string())
            .collect();
        names
            .iter()
            .all(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_lowercase() || c == '_'))
            .then_some(MayUse::Only(names))
    }

    /// The ranks as the layer check takes them.
    fn layers(&self) -> Layers {
        let mut by_rank: BTreeMap<usize, Vec<&str>> = BTreeMap::new();
        for row in &self.rows {
            by_rank.entry(row.rank).or_default().push(&row.module);
        }
        let table: Vec<&[&str]> = by_rank.values().map(Vec::as_slice).collect();
        Layers::new(&table, SAME_RANK_ALLOWED)
    }
}

/// ARCHITECTURE.md's layer table, read once.
fn documented_layers() -> &'static DocTable {
    static TABLE: OnceLock<DocTable> = OnceLock::new();
    TABLE.get_or_init(|| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("ARCHITECTURE.md");
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        DocTable::parse(&text).unwrap_or_else(|e| panic!("ARCHITECTURE.md: {e}"))
    })
}

/// Every use the "may use" column of `table` does not allow.
fn check_may_use(uses: Vec<ModuleUse>, table: &DocTable) -> Vec<String> {
    let rank: BTreeMap<&str, usize> = table
        .rows
        .iter()
        .map(|r| (r.module.as_str(), r.rank))
        .collect();
    let mut problems = BTreeSet::new();
    for u in uses {
        let Some(row) = table.rows.iter().find(|r| r.module == u.from) else {
            continue; // not in the table: the layer check reports it
        };
        let allowed = match &row.may_use {
            MayUse::Nothing => false,
            MayUse::UpTo(n) => rank.get(u.to.as_str()).is_some_and(|r| r <= n),
            MayUse::Only(names) => names.contains(&u.to),
        };
        if !allowed {
            problems.insert(format!(
                "{}:{} uses {} from {}, whose row says it may use {:?}",
                u.file, u.line, u.shown, u.from, row.may_use
            ));
        }
    }
    problems.into_iter().collect()
}

/// Every reference from one top-level module to another of the same or a higher rank, and
/// every top-level module missing from the table.
fn check_layers(tree: &Tree, layers: &Layers) -> Vec<String> {
    let mut problems = BTreeSet::new();
    let mut unknown = BTreeSet::new();
    for (name, place) in &top_level_modules(tree) {
        if !layers.rank.contains_key(name) {
            unknown.insert(format!(
                "top-level module `{name}` ({place}) is not in the layer table: add it to the layer table of ARCHITECTURE.md"
            ));
        }
    }
    for u in module_uses(tree) {
        let Some(&from_rank) = layers.rank.get(&u.from) else {
            continue; // reported above
        };
        let Some(&to_rank) = layers.rank.get(&u.to) else {
            continue; // `to` is a top-level module too: reported once above
        };
        let sideways =
            to_rank == from_rank && !layers.allowed.contains(&(u.from.clone(), u.to.clone()));
        if to_rank > from_rank || sideways {
            let why = if sideways {
                " (same rank: sideways use; allow the pair in SAME_RANK_ALLOWED if it must be)"
            } else {
                ""
            };
            problems.insert((
                u.file.clone(),
                u.line,
                format!(
                    "{}:{} uses {} (rank {to_rank}) from {} (rank {from_rank}){why}",
                    u.file, u.line, u.shown, u.from
                ),
            ));
        }
    }
    unknown
        .into_iter()
        .chain(problems.into_iter().map(|(_, _, m)| m))
        .collect()
}

/// One use of a top-level module by another, where it is written.
struct ModuleUse {
    /// The using module (`server`).
    from: String,
    /// The used module (`run`).
    to: String,
    /// The file and line of the path.
    file: String,
    line: usize,
    /// The path as the report shows it.
    shown: String,
}

/// Every use of one top-level module by another in code that is not test-only (lib.rs
/// and main.rs are exempt: they declare the modules).
fn module_uses(tree: &Tree) -> Vec<ModuleUse> {
    let mut uses = Vec::new();
    for file in tree.files.iter().filter(|f| !f.test_only) {
        let Some(from) = file.module.first() else {
            continue;
        };
        for r in &file.refs {
            let explicit = matches!(r.segs[0].as_str(), "crate" | "self" | "super")
                || r.segs[0] == tree.crate_name;
            if !explicit {
                continue; // a child module or a local name: stays inside this module
            }
            let Some(abs) = tree.absolute(file.krate, &r.scope, r, false, 0) else {
                continue;
            };
            let Some((to, module_len)) = top_module(tree, &abs) else {
                continue;
            };
            if to == *from {
                continue;
            }
            uses.push(ModuleUse {
                from: from.clone(),
                shown: shown_path(r, &abs, module_len),
                to,
                file: file.rel.clone(),
                line: r.line,
            });
        }
    }
    uses
}

/// The top-level module an absolute path leads into, and how many of its segments name
/// modules; a name defined at the crate root (lib.rs) counts as the module that defines it,
/// found through lib.rs's re-exports, and is ignored when lib.rs defines it itself.
fn top_module(tree: &Tree, abs: &ModKey) -> Option<(String, usize)> {
    let (krate, segs) = abs;
    let first = segs.first()?;
    let module_len = (1..=segs.len())
        .rev()
        .find(|n| tree.modules.contains_key(&(*krate, segs[..*n].to_vec())))
        .unwrap_or(0);
    if module_len > 0 {
        return Some((first.clone(), module_len));
    }
    let file = &tree.files[tree.resolve(abs, 0)?.file()];
    Some((file.module.first()?.clone(), 0))
}

/// A path as the report shows it: as written, down to the deepest module it names
/// (`crate::run::trace`), with the resolved form when written relative to `super`/`self`.
fn shown_path(r: &Ref, abs: &ModKey, module_len: usize) -> String {
    let keep = if module_len == 0 {
        r.segs.len()
    } else {
        r.segs.len() - (abs.1.len() - module_len)
    };
    let written = r.segs[..keep].join("::");
    if matches!(r.segs[0].as_str(), "super" | "self") {
        let krate = if abs.0 == Crate::Lib {
            "crate"
        } else {
            "crate(bin)"
        };
        let resolved = abs.1[..abs.1.len() - (r.segs.len() - keep)].join("::");
        format!("{written} (= {krate}::{resolved})")
    } else {
        written
    }
}

// ---------------------------------------------------------------------------------------------
// Check 2: no cycles between files.

/// One file-to-file dependency and the line that creates it.
struct Edge {
    from: usize,
    to: usize,
    line: usize,
    path: Vec<String>,
}

/// The file graph. `mod x;` is structure, not an edge. A `pub use` is an edge only if the
/// file's own code uses the name; otherwise it merely passes the item through, and whoever
/// names it via this module is resolved straight to the defining file. So a mod.rs that
/// re-exports its children, and children that use what mod.rs itself defines, do not make a
/// cycle; a child that reaches a sibling through mod.rs's re-export depends on the sibling.
fn edges(tree: &Tree) -> Vec<Edge> {
    let mut out = Vec::new();
    for (from, file) in tree.files.iter().enumerate().filter(|(_, f)| !f.test_only) {
        for r in &file.refs {
            if let Some(import) = &r.import {
                let used = import
                    .local
                    .as_ref()
                    .is_some_and(|l| file.used_idents.contains(l));
                if import.public && !used {
                    continue;
                }
            }
            let Some(abs) = tree.absolute(file.krate, &r.scope, r, true, 0) else {
                continue;
            };
            let Some(target) = tree.resolve(&abs, 0) else {
                continue;
            };
            let module_import = matches!(&r.import, Some(i) if !i.glob);
            let to = match target {
                // `use crate::run;` alone: what counts is what is used through it.
                Target::Module(_) if module_import => continue,
                t => t.file(),
            };
            if to != from && !tree.files[to].test_only {
                out.push(Edge {
                    from,
                    to,
                    line: r.line,
                    path: r.segs.clone(),
                });
            }
        }
    }
    out
}

/// Every strongly connected component of more than one file, with the edges inside it.
fn find_cycles(tree: &Tree) -> Vec<String> {
    let edges = edges(tree);
    let n = tree.files.len();
    let mut next: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
    for e in &edges {
        next[e.from].insert(e.to);
    }
    let components = tarjan(&next);
    let mut out = Vec::new();
    for comp in components.into_iter().filter(|c| c.len() > 1) {
        let names: BTreeSet<&str> = comp.iter().map(|&f| tree.files[f].rel.as_str()).collect();
        let names: Vec<&str> = names.into_iter().collect();
        let mut text = format!("cycle through {} files: {}", comp.len(), names.join(", "));
        // One line per source line and target, its paths grouped: `super::{A, B}`.
        let mut lines: BTreeMap<(&str, usize, &str), BTreeSet<&[String]>> = BTreeMap::new();
        for e in edges
            .iter()
            .filter(|e| comp.contains(&e.from) && comp.contains(&e.to))
        {
            let key = (
                tree.files[e.from].rel.as_str(),
                e.line,
                tree.files[e.to].rel.as_str(),
            );
            lines.entry(key).or_default().insert(&e.path);
        }
        for ((from, line, to), paths) in lines {
            text.push_str(&format!(
                "\n  {from}:{line} uses {} -> {to}",
                grouped(&paths)
            ));
        }
        out.push(text);
    }
    out
}

/// Paths as one `use`-like tree: `a::b::C` alone, or `a::b::{C, D}` for several.
fn grouped(paths: &BTreeSet<&[String]>) -> String {
    let all: Vec<&[String]> = paths.iter().copied().collect();
    if all.len() == 1 {
        return all[0].join("::");
    }
    let shortest = all.iter().map(|p| p.len()).min().unwrap_or(0);
    let common = (0..shortest.saturating_sub(1))
        .take_while(|&i| all.iter().all(|p| p[i] == all[0][i]))
        .count();
    let tails: Vec<String> = all.iter().map(|p| p[common..].join("::")).collect();
    format!("{}::{{{}}}", all[0][..common].join("::"), tails.join(", "))
}

/// Tarjan's strongly connected components; each component sorted, the list in file order.
fn tarjan(next: &[BTreeSet<usize>]) -> Vec<BTreeSet<usize>> {
    struct State<'a> {
        next: &'a [BTreeSet<usize>],
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on_stack: Vec<bool>,
        stack: Vec<usize>,
        counter: usize,
        out: Vec<BTreeSet<usize>>,
    }
    fn visit(s: &mut State, v: usize) {
        s.index[v] = Some(s.counter);
        s.low[v] = s.counter;
        s.counter += 1;
        s.stack.push(v);
        s.on_stack[v] = true;
        for &w in s.next[v].iter() {
            match s.index[w] {
                None => {
                    visit(s, w);
                    s.low[v] = s.low[v].min(s.low[w]);
                }
                Some(iw) if s.on_stack[w] => s.low[v] = s.low[v].min(iw),
                Some(_) => {}
            }
        }
        if Some(s.low[v]) == s.index[v] {
            let mut comp = BTreeSet::new();
            while let Some(w) = s.stack.pop() {
                s.on_stack[w] = false;
                comp.insert(w);
                if w == v {
                    break;
                }
            }
            s.out.push(comp);
        }
    }
    let n = next.len();
    let mut s = State {
        next,
        index: vec![None; n],
        low: vec![0; n],
        on_stack: vec![false; n],
        stack: Vec::new(),
        counter: 0,
        out: Vec::new(),
    };
    for v in 0..n {
        if s.index[v].is_none() {
            visit(&mut s, v);
        }
    }
    s.out.sort_by_key(|c| c.first().copied());
    s.out
}

// ---------------------------------------------------------------------------------------------
// Check 3: each type name defined once.

fn duplicate_types(tree: &Tree) -> Vec<String> {
    let mut by_name: BTreeMap<&str, Vec<String>> = BTreeMap::new();
    for file in tree.files.iter().filter(|f| !f.test_only) {
        for d in file.defs.iter().filter(|d| TYPE_KINDS.contains(&d.kind)) {
            by_name
                .entry(&d.name)
                .or_default()
                .push(format!("{}:{} ({})", file.rel, d.line, d.kind));
        }
    }
    by_name
        .into_iter()
        .filter(|(_, places)| places.len() > 1)
        .map(|(name, places)| {
            format!(
                "`{name}` is defined {} times: {}",
                places.len(),
                places.join(", ")
            )
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// The checker's own tests, on small inline trees.

#[cfg(test)]
mod checker {
    use super::*;

    fn tree(files: &[(&str, &str)]) -> Tree {
        let sources = files
            .iter()
            .map(|(p, s)| (p.to_string(), s.to_string()))
            .collect();
        Tree::parse(&sources, "lcsim").unwrap_or_else(|e| panic!("{e}"))
    }

    fn file<'a>(t: &'a Tree, rel: &str) -> &'a FileFacts {
        t.files
            .iter()
            .find(|f| f.rel == rel)
            .unwrap_or_else(|| panic!("{rel} not reached"))
    }

    /// The paths a file writes, resolved to absolute form (`crate::...`), as strings.
    fn absolute_refs(t: &Tree, rel: &str) -> Vec<String> {
        let f = file(t, rel);
        f.refs
            .iter()
            .filter_map(|r| t.absolute(f.krate, &r.scope, r, false, 0))
            .map(|(_, segs)| format!("crate::{}", segs.join("::")))
            .collect()
    }

    const LIB: &str = "pub mod a; pub mod b; pub mod c;";

    #[test]
    fn grouped_use_trees_give_every_leaf() {
        let t = tree(&[
            ("src/lib.rs", LIB),
            (
                "src/a.rs",
                "use crate::{b, c::{self, D as E, f::*}};\nuse crate::b::G;",
            ),
            ("src/b.rs", "pub struct G;"),
            ("src/c.rs", "pub struct D; pub mod f {}"),
        ]);
        assert_eq!(
            absolute_refs(&t, "src/a.rs"),
            [
                "crate::b",
                "crate::c",
                "crate::c::D",
                "crate::c::f",
                "crate::b::G"
            ]
        );
        let lines: Vec<usize> = file(&t, "src/a.rs").refs.iter().map(|r| r.line).collect();
        assert_eq!(lines, [1, 1, 1, 1, 2]);
    }

    #[test]
    fn cfg_test_code_and_files_are_ignored() {
        let t = tree(&[
            ("src/lib.rs", LIB),
            (
                "src/a.rs",
                "#[cfg(test)] mod tests { use crate::c::X; }\n\
                 #[cfg(all(test, feature = \"x\"))] fn helper() { crate::c::f(); }\n\
                 #[cfg(test)] mod more;\n\
                 #[cfg(not(test))] fn real() { crate::b::g(); }\n\
                 struct S { #[cfg(test)] probe: crate::c::Probe }",
            ),
            ("src/a/more.rs", "use crate::c::Y; struct Twice;"),
            ("src/b.rs", "pub fn g() {}"),
            ("src/c.rs", "struct Twice;"),
        ]);
        assert_eq!(absolute_refs(&t, "src/a.rs"), ["crate::b::g"]);
        assert!(file(&t, "src/a/more.rs").test_only);
        assert!(duplicate_types(&t).is_empty(), "{:?}", duplicate_types(&t));
    }

    #[test]
    fn comments_strings_and_lifetimes_are_not_paths() {
        let t = tree(&[
            ("src/lib.rs", LIB),
            (
                "src/a.rs",
                "//! See crate::c::X.\n/* crate::c::Y /* nested crate::c::Z */ */\n\
                 /// Uses [`crate::c::W`].\n\
                 fn f<'a>(s: &'a str) -> &'a str { let _ = 'c'; let _ = \"crate::c::V\"; \
                 let _ = r##\"crate::c::U \"# \"##; s }\n\
                 fn g() { println!(\"{}\", crate::b::h()); }",
            ),
            ("src/b.rs", "pub fn h() -> u8 { 0 }"),
            ("src/c.rs", ""),
        ]);
        assert_eq!(absolute_refs(&t, "src/a.rs"), ["crate::b::h"]);
    }

    #[test]
    fn super_paths_that_climb_out_are_resolved() {
        let t = tree(&[
            ("src/lib.rs", "pub mod low; pub mod high;"),
            ("src/low/mod.rs", "pub mod inner;"),
            ("src/low/inner.rs", "use super::super::high::Thing;\nfn f() { super::helper(); }\nmod deep { fn g() { super::super::super::high::h(); } }"),
            ("src/high.rs", "pub struct Thing; pub fn h() {}"),
        ]);
        assert_eq!(
            absolute_refs(&t, "src/low/inner.rs"),
            ["crate::high::Thing", "crate::low::helper", "crate::high::h"]
        );
        let layers = Layers::new(&[&["low"], &["high"]], &[]);
        assert_eq!(
            check_layers(&t, &layers),
            [
                "src/low/inner.rs:1 uses super::super::high (= crate::high) (rank 1) from low (rank 0)",
                "src/low/inner.rs:3 uses super::super::super::high (= crate::high) (rank 1) from low (rank 0)",
            ]
        );
        assert!(check_layers(&t, &Layers::new(&[&["high"], &["low"]], &[])).is_empty());
    }

    #[test]
    fn same_rank_and_unknown_modules_fail() {
        let files = [
            ("src/lib.rs", "pub mod a; pub mod b; pub mod extra;"),
            ("src/main.rs", "mod cli;"),
            ("src/cli.rs", "use lcsim::a::X; fn f() { lcsim::b::g(); }"),
            ("src/a.rs", "pub struct X; fn f() { crate::b::g(); }"),
            ("src/b.rs", "pub fn g() {}"),
            ("src/extra.rs", ""),
        ];
        let t = tree(&files);
        let problems = check_layers(&t, &Layers::new(&[&["a", "b"], &["cli"]], &[]));
        assert_eq!(
            problems,
            [
                "top-level module `extra` (src/extra.rs) is not in the layer table: add it to the layer table of ARCHITECTURE.md",
                "src/a.rs:1 uses crate::b (rank 0) from a (rank 0) (same rank: sideways use; allow the pair in SAME_RANK_ALLOWED if it must be)",
            ]
        );
        let allowed = check_layers(
            &t,
            &Layers::new(&[&["a", "b", "extra"], &["cli"]], &[("a", "b")]),
        );
        assert!(allowed.is_empty(), "{allowed:?}");
        let upward = check_layers(&t, &Layers::new(&[&["cli", "extra"], &["a"], &["b"]], &[]));
        assert_eq!(
            upward,
            [
                "src/a.rs:1 uses crate::b (rank 2) from a (rank 1)",
                "src/cli.rs:1 uses lcsim::a (rank 1) from cli (rank 0)",
                "src/cli.rs:1 uses lcsim::b (rank 2) from cli (rank 0)",
            ]
        );
    }

    #[test]
    fn re_exports_do_not_make_parent_child_cycles() {
        let t = tree(&[
            ("src/lib.rs", "pub mod m;"),
            (
                "src/m/mod.rs",
                "pub mod x; pub mod y;\npub use x::X;\npub use y::Y;\npub struct Shared;",
            ),
            ("src/m/x.rs", "use super::Shared;\npub struct X(Shared);"),
            // Y reaches X through mod.rs's re-export: an edge y -> x, not y -> mod.rs.
            ("src/m/y.rs", "use super::X;\npub struct Y(X);"),
        ]);
        assert!(find_cycles(&t).is_empty(), "{:?}", find_cycles(&t));
        let e: Vec<(String, String)> = edges(&t)
            .iter()
            .map(|e| (t.files[e.from].rel.clone(), t.files[e.to].rel.clone()))
            .collect();
        assert!(
            e.contains(&("src/m/y.rs".into(), "src/m/x.rs".into())),
            "{e:?}"
        );
        assert!(
            e.contains(&("src/m/x.rs".into(), "src/m/mod.rs".into())),
            "{e:?}"
        );
    }

    #[test]
    fn real_cycles_are_reported_with_their_lines() {
        let t = tree(&[
            ("src/lib.rs", "pub mod m; pub mod n;"),
            (
                "src/m/mod.rs",
                "pub mod x;\npub use x::X;\npub struct Shared;\npub fn make() -> X { X(Shared) }",
            ),
            (
                "src/m/x.rs",
                "use super::Shared;\npub struct X(pub Shared);\npub fn f() { crate::n::g() }",
            ),
            ("src/n.rs", "use crate::m::x;\npub fn g() { x::f() }"),
        ]);
        let cycles = find_cycles(&t);
        assert_eq!(
            cycles,
            [
                "cycle through 3 files: src/m/mod.rs, src/m/x.rs, src/n.rs\n  \
              src/m/mod.rs:2 uses x::X -> src/m/x.rs\n  \
              src/m/x.rs:1 uses super::Shared -> src/m/mod.rs\n  \
              src/m/x.rs:3 uses crate::n::g -> src/n.rs\n  \
              src/n.rs:2 uses x::f -> src/m/x.rs"
            ]
        );
    }

    #[test]
    fn duplicate_type_names_are_reported() {
        let t = tree(&[
            ("src/lib.rs", "pub mod a; pub mod b;"),
            (
                "src/a.rs",
                "pub struct World;\nfn f() { struct Local; }\npub type Id = u32;",
            ),
            (
                "src/b.rs",
                "pub enum World { A }\nmod inner { pub trait Local {} }\nfn id() {}",
            ),
        ]);
        assert_eq!(
            duplicate_types(&t),
            [
                "`Local` is defined 2 times: src/a.rs:2 (struct), src/b.rs:2 (trait)",
                "`World` is defined 2 times: src/a.rs:1 (struct), src/b.rs:1 (enum)",
            ]
        );
    }
}
