"""``python app/launch.py [streamlit run options]``: the dashboard's server, as ``labkit dashboard`` starts it.

``streamlit run app/streamlit_app.py`` with two additions, both before Streamlit serves:

* the warm-up (:func:`support.warm_before_serving`): the unit registry, the readers, the workflows,
  plotly, what reading a run folder back needs, and with ``LABKIT_PRELOAD_SAMPLE=1`` (``labkit
  dashboard --sample``) the bundled sample run opened (copied from labkit's cache folder where it was
  processed before). Imports and processing are CPU work under the interpreter's one lock: done in a
  thread beside Streamlit's start they slow that start by as much as they take, so they are done
  first, in this thread, and the first page and the first explorer find them done; only what the
  first page does not use (xarray, netCDF4) is imported once the server serves, while a browser
  loads the page's scripts;
* Streamlit's scan of the installed distributions for components (at its runtime's start) reads
  each distribution's metadata file as text before parsing it (:func:`quick_component_filter`).
"""
import os
import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
_NAME = re.compile(r"^Name:[ \t]*(\S+)", re.MULTILINE)


def quick_component_filter() -> bool:
    """Make Streamlit's filter of the distributions that may hold components
    (``manifest_scanner._is_likely_streamlit_component_package``) skip a distribution whose metadata
    text does not contain "streamlit" and whose name starts with neither "st-" nor "st_", without
    parsing that text; every other distribution goes to Streamlit's own filter.

    The result is the same for every distribution: Streamlit's filter accepts a name, summary or
    ``Requires-Dist`` containing "streamlit" (all in the metadata text), or a name starting with
    "streamlit-", "streamlit_", "st-" or "st_". Parsing each file as an e-mail message is what makes
    its scan slow (~1 s of the server's start for 729 distributions here). Returns whether the filter
    was replaced (False for a Streamlit without it)."""
    try:
        from streamlit.components.v2 import manifest_scanner
    except ImportError:
        return False
    full = getattr(manifest_scanner, "_is_likely_streamlit_component_package", None)
    if full is None or getattr(full, "labkit_quick", False):
        return full is not None

    def quick(dist) -> bool:
        try:
            text = dist.read_text("METADATA") or dist.read_text("PKG-INFO")
        except Exception:  # noqa: BLE001 - Streamlit's own filter decides
            text = None
        if text is None:
            return full(dist)
        name = _NAME.search(text)
        if "streamlit" not in text.lower() and not (name and name.group(1).lower().startswith(("st-", "st_"))):
            return False
        return full(dist)

    quick.labkit_quick = True
    manifest_scanner._is_likely_streamlit_component_package = quick
    return True


def main(argv=None) -> int:
    if str(HERE) not in sys.path:
        sys.path.insert(0, str(HERE))
    from streamlit.web import cli  # Streamlit itself, imported here before anything else

    import support

    quick_component_filter()
    support.warm_before_serving(sample=os.environ.get("LABKIT_PRELOAD_SAMPLE") == "1"
                                and os.environ.get("LABKIT_AUTH", "none") == "none")
    args = sys.argv[1:] if argv is None else list(argv)
    return cli.main(["run", str(HERE / "streamlit_app.py"), *args], prog_name="streamlit", standalone_mode=True)


if __name__ == "__main__":
    sys.exit(main())
