/* The Campbell page's drawing script (simulate --campbell --html).
 * Embedded at build time by tools/embed.sh, after uPlot and after the
 * page's data object CB (written by src/simout/campbell_html.c): speeds
 * CB.rpm, tracks CB.tracks [{label, colour, f}], order lines CB.orders and
 * the frequency axis limit CB.fmax.  When drawn it writes "plots: 1" into
 * #td-status. */
(function(){var st=document.getElementById('td-status');
if(typeof uPlot==='undefined'){st.textContent='chart library not embedded';return;}
var series=[{label:'speed (rpm)'}],data=[CB.rpm];
CB.tracks.forEach(function(t){series.push({label:t.label,stroke:t.colour,width:1.5,spanGaps:false});data.push(t.f);});
CB.orders.forEach(function(o){series.push({label:o+'X',stroke:'#000',dash:[6,4],width:1});data.push(CB.rpm.map(function(r){return o*r/60;}));});
var el=document.getElementById('plot-campbell');
var w=Math.max(600,Math.min(1100,el.clientWidth||900));
var u=new uPlot({title:'Campbell diagram: damped natural frequencies of the tracked modes',width:w,height:480,series:series,scales:{x:{time:false},y:{range:[0,CB.fmax]}},axes:[{label:'speed (rpm)'},{label:'frequency (Hz)'}]},data,el);
st.textContent='plots: 1';})();
