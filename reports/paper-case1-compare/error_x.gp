# deltatune figure 'error_x': Tracking error in x, paper-case1, scenario nominal
# Data: error_x.csv, columns (1-based): 1=t_s, 2=NPD_e_x_mm, 3=PD-SMC_e_x_mm, 4=NPD-SMC_e_x_mm
# Redraw in this folder: gnuplot error_x.gp  (writes error_x.png)
if (!exists('outfile')) outfile = 'error_x.png'
if (strstrt(GPVAL_TERMINALS, "pngcairo") > 0) {
  set terminal pngcairo size 900,420 noenhanced font "Sans,10"
} else {
  set terminal png size 900,420 noenhanced
}
set output outfile
set datafile separator comma
set style fill solid 0.55 border -1

set title 'Tracking error in x, paper-case1, scenario nominal'
unset arrow
unset logscale
set size noratio
set xtics autofreq
set grid
unset bmargin
set boxwidth 0.6 relative
set xlabel 't [s]'
set ylabel 'e_x = x_d - x [mm]'
set key top right box opaque samplen 2
unset colorbox
set autoscale y
set autoscale x
set format x "% h"
plot 'error_x.csv' skip 1 using 1:2 with lines lw 1.2 dt 1 lc rgb '#1f77b4' title 'NPD', \
     '' skip 1 using 1:3 with lines lw 1.2 dt 1 lc rgb '#ff7f0e' title 'PD-SMC', \
     '' skip 1 using 1:4 with lines lw 1.2 dt 1 lc rgb '#2ca02c' title 'NPD-SMC'
set output
