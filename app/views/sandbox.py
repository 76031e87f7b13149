"""Model sandbox: the Li et al. (2015) model's sensitivity curves (thesis Figs. 8-24), live."""
import numpy as np
import plotly.graph_objects as go
import streamlit as st

from labkit.models import li2015
from labkit.units import Quantity as Q

st.title("Model sandbox: Li et al. (2015)")
st.caption("Multi-layer pack, Hertz contact + Kozeny–Carman (thesis chapter 3, Eq. 17–27). "
           "Move the sliders; the curves are recomputed in one vectorised call.")

FIGURES = {
    "Conductivity vs closure stress, several proppant moduli (Fig. 21)": ("closure_stress", "proppant_modulus",
                                                                         "conductivity"),
    "Conductivity vs closure stress, several proppant sizes (Fig. 22)": ("closure_stress", "proppant_diameter",
                                                                        "conductivity"),
    "Permeability vs closure stress, several proppant sizes (Fig. 23)": ("closure_stress", "proppant_diameter",
                                                                        "permeability"),
    "Conductivity vs proppant diameter, several proppant moduli (Fig. 18)": ("proppant_diameter", "proppant_modulus",
                                                                            "conductivity"),
    "Conductivity vs proppant diameter, several formation moduli (Fig. 19)": ("proppant_diameter",
                                                                             "formation_modulus", "conductivity"),
    "Permeability vs proppant diameter, several proppant moduli (Fig. 20)": ("proppant_diameter", "proppant_modulus",
                                                                            "permeability"),
    "α, β, h vs closure stress (Fig. 16)": ("closure_stress", None, "abh"),
    "α, β, h vs proppant diameter (Fig. 15)": ("proppant_diameter", None, "abh"),
}
choice = st.selectbox("Figure", list(FIGURES), key="sandbox_figure")
x_name, family, what = FIGURES[choice]

with st.sidebar:
    st.header("Parameters")
    stress_max = st.slider("closure stress range up to [psi]", 2000, 30000, 20000, 1000)
    stress = st.slider("closure stress p [psi] (when not on the x axis)", 0, 30000, 2900, 100)
    d1 = st.slider("proppant diameter D1 [mm]", 0.1, 3.0, 0.936, 0.01)
    d = st.slider("initial width D [mm]", 1.0, 20.0, 5.0, 0.1)
    e1 = st.select_slider("proppant modulus E1 [MPa]", [10, 100, 500, 1000, 2000, 5000, 10000, 20000, 41306, 60000,
                                                         100000, 1000000], value=10000)
    e2 = st.select_slider("formation modulus E2 [MPa]", [10, 100, 400, 1100, 2000, 5000, 10000, 15000, 30000,
                                                          100000, 1000000], value=2000)
    nu1 = st.slider("proppant Poisson ν1", 0.0, 0.5, 0.2, 0.01)
    nu2 = st.slider("formation Poisson ν2", 0.0, 0.5, 0.2, 0.01)
    d2 = st.slider("formation thickness D2 [mm]", 0.0, 100.0, 20.0, 1.0)
    k = st.slider("distance coefficient K", 1.0, 3.0, 1.0, 0.05)

FAMILIES = {
    "proppant_modulus": ("E1", "MPa", [2000, 5000, 10000, 30000, 100000]),
    "formation_modulus": ("E2", "MPa", [2000, 5000, 10000, 30000]),
    "proppant_diameter": ("D1", "mm", [0.332, 0.475, 0.635, 1.004, 1.417]),  # 40/70 ... 12/18 medians
}
X = {"closure_stress": (np.linspace(0, stress_max, 201), "psi", "closure stress [psi]"),
     "proppant_diameter": (np.linspace(0.1, 3.0, 146), "mm", "proppant diameter D1 [mm]")}
xs, x_unit, x_label = X[x_name]

base = dict(closure_stress=Q(stress, "psi"), proppant_diameter=Q(d1, "mm"), initial_width=Q(d, "mm"),
            proppant_modulus=Q(e1, "MPa"), formation_modulus=Q(e2, "MPa"), proppant_poisson=nu1,
            formation_poisson=nu2, formation_thickness=Q(d2, "mm"), distance_coefficient=k)
base[x_name] = Q(xs, x_unit)
if family:
    sym, unit, values = FAMILIES[family]
    base[family] = Q(np.array(values, dtype=float), unit)
ds = li2015.sweep(**base)

fig = go.Figure()
if what == "abh":
    for var, label in (("alpha", "α: half the aperture closure"), ("beta", "β: deformation"),
                       ("embedment", "h: embedment")):
        fig.add_trace(go.Scatter(x=xs, y=ds[var].values * 1e3, name=label, mode="lines"))
    fig.update_yaxes(title_text="[mm]")
else:
    factor, ylabel = ((1 / (9.869233e-16 * 0.3048), "conductivity [mD·ft]") if what == "conductivity"
                      else (1 / 9.869233e-13, "permeability [D]"))
    for j, v in enumerate(ds[family].values):
        y = ds[what].isel({family: j}).values * factor
        fig.add_trace(go.Scatter(x=xs, y=y, name=f"{sym} = {v:g} {unit}", mode="lines"))
    fig.update_yaxes(title_text=ylabel)
fig.update_layout(template="plotly_white", height=520, xaxis_title=x_label, margin=dict(l=60, r=20, t=30, b=50))
st.plotly_chart(fig, width="stretch", key="sandbox_chart")
closed = ds["closed"].values
if closed.any():
    st.caption(f"{int(closed.sum())} of {closed.size} points are a closed pack (porosity or width reached 0): "
               "permeability and conductivity are 0 there.")
